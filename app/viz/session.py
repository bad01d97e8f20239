"""One browser tab of the 3D view: the job it shows, that job's cell in its scene, and the
playback controls (job selector, time slider, play/pause, speed, layers).

Everything is drawn in the client's own scene (`client.scene`), so two tabs can show two jobs.
The viewer's loop calls `poll` (new frames and step results from the store) and `tick` (advance
the playback clock, redraw the robot and parts when the shown frame changes). A tab may show a
robot instead of a job (`show_robot`): its cell, and the arm at its home joints, unmoving.
"""

from __future__ import annotations

import contextlib
import io
import logging
import threading
import time
from typing import Any, Protocol

import numpy as np
import viser
from PIL import Image
from viser._messages import RemoveNotificationMessage

from app.store import queries as q
from app.store.db import Database
from app.store.tables import TERMINAL_STATES, Job, Step
from app.viz import belief, cell, draw, status
from app.viz.draw import ROOT
from app.viz.grasp_marks import draw_grasps
from app.viz.kinematics import RobotModel
from app.viz.status import short
from app.viz.timeline import Frame, Timeline

SPEEDS = {"0.5x": 0.5, "1x": 1.0, "2x": 2.0, "4x": 4.0}
JOB_REFRESH_S = 0.5  # how often the job row and its steps are re-read (pause, stop, cancel)
# While playing, the robot moves every tick but the panel (status, slider) only this often:
# re-rendering the panel costs a software-WebGL browser more than moving the meshes.
GUI_S = 0.5
# Viser's notice that WebGL runs in software: true on most machines here, and it covers the
# top left of the embedded view; hidden a few times in the first seconds (it shows on mount).
SOFTWARE_NOTICE = "webgl-software-rendering"
NOTICE_HIDES_S = (0.5, 1.5, 3.0, 6.0)
LIVE_STATES = ("queued", "running")


class Cells(Protocol):
    """What a Session needs of the viewer that owns it (app/viz/viewer.py's Viewer): the store,
    a log, and the cells and robot models it builds once for all tabs."""

    db: Database
    log: logging.Logger

    def layout(self, job: Job) -> cell.Layout: ...

    def robot_layout(self, robot: str) -> cell.Layout: ...

    def robot_model(self, robot: str) -> RobotModel: ...

    def robot_workspace(self, robot: str) -> dict | None: ...


class Session:
    """The 3D view of one job for one connected client."""

    def __init__(self, client: viser.ClientHandle, viewer: Cells, job_id: str | None,
                 folded: bool = False):
        self.client = client
        self.viewer = viewer
        self._lock = threading.RLock()
        self.job: Job | None = None
        self.robot: str | None = None  # a robot shown at home, without a job
        self.steps: list[Step] = []
        self.model: RobotModel | None = None
        self.timeline = Timeline()
        self.cursor = 0.0  # playback time, s
        self.playing = False
        # Following: a job still going shows its newest frame as soon as it is stored.
        self.following = False
        self._opened, self._notice_hides = time.monotonic(), list(NOTICE_HIDES_S)
        self._shown = -1  # index of the frame drawn
        self._gui_at = 0.0  # when the panel was last updated (monotonic s)
        self._job_checked, self._seek_end = 0.0, False  # a finished job opens on its last frame
        self._links: dict[int, Any] = {}
        self._tools: draw.ToolMarks | None = None
        self._parts: dict[str, Any] = {}
        self._keypoints: set[int] = set()
        self._grasps: set[int] = set()  # steps whose grasp marks are drawn
        self._path_counts: dict[int | None, int] = {}
        self._frame_sha: str | None = None
        self._frustum: Any = None
        self._root: Any = None
        self._layers: dict[str, Any] = {}  # "path", "keypoints", "belief": frames that group them
        self._believed: list[Any] = []  # the boxes of the newest rehearsal drawn
        self._event_seq = 0  # the job's events read so far (for its rehearsals)
        self._ids: dict[str, str] = {}  # dropdown option -> job id
        self._build_gui(folded)
        # From the front right: product (y -0.5), robot and deposit (y 0.7) left of the panel.
        client.camera.position = (1.15, -1.0, 0.85)
        client.camera.look_at = (0.25, 0.15, 0.2)
        if job_id:
            self.load(job_id)

    # --- GUI ---------------------------------------------------------------------------------

    def _build_gui(self, folded: bool) -> None:
        """The panel; `folded` (a narrow page): all but the title and status line in a closed
        folder, so the panel covers little of the cell."""
        gui = self.client.gui
        self.gui_title = gui.add_markdown("**ACT-FLEX** 3D view: no job selected")
        playback = gui.add_folder("Playback", expand_by_default=False) if folded \
            else contextlib.nullcontext()
        if folded:
            self.gui_status = gui.add_markdown("waiting for scene frames")
        with playback:
            self._build_controls(gui, folded)

    def _build_controls(self, gui: Any, folded: bool) -> None:
        self.gui_job = gui.add_dropdown("Job", ("(none)",), initial_value="(none)",
                                        hint="jobs, newest first")
        if not folded:
            self.gui_status = gui.add_markdown("waiting for scene frames")
        self.gui_time = gui.add_slider("Time (s)", min=0.0, max=0.1, step=0.1, initial_value=0.0)
        self.gui_play = gui.add_button("Play", hint="replay from the start when at the end")
        with gui.add_folder("Options", expand_by_default=False):
            self.gui_speed = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value="1x")
            self.gui_path = gui.add_checkbox("Tool path", True)
            self.gui_keypoints = gui.add_checkbox("Keypoints", True)
            self.gui_belief = gui.add_checkbox(
                "Show believed parts", True,
                hint="the parts the job's newest rehearsal believed, from the camera alone")

        @self.gui_job.on_update
        def _(event: viser.GuiEvent) -> None:
            job_id = self._ids.get(self.gui_job.value)
            if event.client is not None and job_id and (not self.job or job_id != self.job.id):
                self.load(job_id)

        @self.gui_time.on_update
        def _(event: viser.GuiEvent) -> None:
            if event.client is not None:  # a person dragged it; our own updates have no client
                with self._lock:
                    self.playing = self.following = False
                    self.cursor = float(self.gui_time.value)
                    self._show(self.timeline.index_at(self.cursor))

        @self.gui_play.on_click
        def _(_event: viser.GuiEvent) -> None:
            with self._lock:
                if self.following:  # Pause on a live job: hold this frame, the job goes on
                    self.playing = self.following = False
                    return
                self.playing = not self.playing
                live = self.job is not None and self.job.status in LIVE_STATES
                if self.playing and self.cursor >= self.timeline.duration - 1e-6 and not live:
                    self.cursor = 0.0

        for layer, box in self._layer_boxes():
            box.on_update(lambda _event, layer=layer, box=box: self._toggle(layer, box.value))

    def _layer_boxes(self) -> tuple[tuple[str, Any], ...]:
        """Each layer of the scene and the checkbox that shows it."""
        return (("path", self.gui_path), ("keypoints", self.gui_keypoints),
                ("belief", self.gui_belief))

    def _toggle(self, layer: str, visible: bool) -> None:
        with self._lock:
            if layer in self._layers:
                self._layers[layer].visible = visible

    def set_jobs(self, jobs: list[Job]) -> None:
        """Offer these jobs in the selector (the shown one stays selected)."""
        ids = {short(j.id): j.id for j in jobs}
        if self.job and short(self.job.id) not in ids:
            ids[short(self.job.id)] = self.job.id
        options = tuple(ids) or ("(none)",)
        if options != tuple(self.gui_job.options):
            self._ids = ids
            self.gui_job.options = options
        if self.job:
            self.gui_job.value = short(self.job.id)

    # --- loading a job -----------------------------------------------------------------------

    def load(self, job_id: str) -> None:
        """Show this job: build its cell, robot and parts; frames follow in `poll`."""
        job = q.get_job(self.viewer.db, job_id)
        layout = self.viewer.layout(job)
        with self._lock:
            self.job, self.robot = job, None
            self._new_scene(self.viewer.robot_model(job.robot), layout)
            self.playing = job.status not in TERMINAL_STATES  # follow a live job as it runs
            self.following = self.playing
            self._seek_end = not self.playing
            self._ids.setdefault(short(job.id), job.id)
            self.gui_title.content = self._title()
            if short(job.id) in self.gui_job.options:
                self.gui_job.value = short(job.id)

    def show_robot(self, name: str) -> None:
        """Show the robot called `name` at home in its cell (the product at the nominal
        placement), with no job: what its dry run checks the home pose in, and the tool-down
        workspace of its dry run when this process has one."""
        layout = self.viewer.robot_layout(name)
        model = self.viewer.robot_model(name)
        with self._lock:
            self.job, self.robot = None, name
            self._new_scene(model, layout)
            draw.draw_workspace(self.client.scene, model.template,
                                self.viewer.robot_workspace(name))
            self.playing = self.following = self._seek_end = False
            self._pose_robot(model.template.home)
            self.gui_title.content = self._title()

    def _new_scene(self, model: RobotModel, layout: cell.Layout) -> None:
        """Replace what the tab draws with this robot in this cell; playback starts over."""
        if self._root is not None:
            self._root.remove()  # removes the previous job's (or robot's) whole tree
        scene = self.client.scene
        self._root = scene.add_frame(ROOT, show_axes=False)
        self._layers = {name: scene.add_frame(f"{ROOT}/{name}", show_axes=False,
                                              visible=box.value)
                        for name, box in self._layer_boxes()}
        self.steps, self.model, self.timeline = [], model, Timeline()
        self.cursor, self._shown, self._job_checked = 0.0, -1, 0.0
        self._links, self._parts, self._keypoints, self._grasps = {}, {}, set(), set()
        self._path_counts, self._frame_sha = {}, None
        self._believed, self._event_seq = [], 0
        scene = self.client.scene
        self._frustum = draw.draw_cell(scene, layout)
        self._links = draw.draw_robot(scene, model, self.viewer.log)
        self._tools = draw.ToolMarks(scene, model, self.viewer.log)
        self._parts = draw.draw_parts(scene, layout)

    def _title(self) -> str:
        return status.title(self.job, self.robot, self.steps)

    # --- from the store ----------------------------------------------------------------------

    def poll(self, now: float) -> bool:
        """Read new frames (and, every JOB_REFRESH_S or at a new step, the job and its steps)
        from the store; returns whether new frames arrived. The viewer calls this every
        POLL_S: a look at the newest seq, rows only when there are new ones."""
        with self._lock:
            if self.job is None or self.model is None:
                return False
            tl = self.timeline
            rows: list = []
            if q.newest_scene_frame_seq(self.viewer.db, self.job.id) > tl.last_seq:
                rows = q.scene_frames_after(self.viewer.db, self.job.id, tl.last_seq)
            step = tl.frames[-1].step_index if tl.frames else None
            added = bool(rows) and tl.extend(rows, self.model.tool_point) > 0
            if added:
                draw.draw_path(self.client.scene, tl, self._path_counts)
                if self._seek_end or self.following:
                    self.cursor = tl.duration
            if now - self._job_checked >= JOB_REFRESH_S or (
                    added and tl.frames[-1].step_index != step):
                self._job_checked = now
                self.job, self.steps = q.job_with_steps(self.viewer.db, self.job.id)
                self.gui_title.content = self._title()
                self._draw_keypoints()
                self._draw_belief()
                self._update_frustum()
            return added

    def _draw_keypoints(self) -> None:
        if self.model is None:
            return
        draw.draw_keypoints(self.client.scene, self.model, self.steps, self._keypoints)
        draw_grasps(self.client.scene, self.model.template, self.steps, self._grasps)

    def _draw_belief(self) -> None:
        """Draw the believed parts of the job's newest rehearsal, replacing older ones."""
        if self.job is None or self.model is None:
            return
        self._event_seq, believed = belief.newest_believed(self.viewer.db, self.job.id,
                                                           self._event_seq)
        if believed is None:
            return
        for handle in self._believed:
            handle.remove()
        scene = self.client.scene
        self._believed = []
        for k, box in enumerate(belief.world_boxes(believed, self.model.template)):
            name = f"{ROOT}/belief/b{k}"
            self._believed.append(scene.add_box(
                name, color=box.rgb, dimensions=box.size, position=box.position,
                wxyz=box.wxyz, opacity=belief.OPACITY, cast_shadow=False))
            scene.add_label(f"{name}/label", box.name, position=(0.0, 0.0, box.size[2] / 2 + 0.02))

    def _update_frustum(self) -> None:
        """Put the newest camera frame the pipeline saw into the camera frustum."""
        shas = [s.frame_sha256 for s in self.steps if s.frame_sha256]
        if not shas or shas[-1] == self._frame_sha or self._frustum is None:
            return
        self._frame_sha = shas[-1]
        blob = q.get_blob(self.viewer.db, self._frame_sha)
        image = Image.open(io.BytesIO(blob.data)).convert("RGB").resize((160, 120))
        self._frustum.image = np.asarray(image)

    # --- playback ----------------------------------------------------------------------------

    def tick(self, dt: float) -> None:
        """Advance the playback clock by dt wall seconds and redraw what changed (poses and
        panel in one websocket message, so the browser applies them in one draw)."""
        with self._lock, self.client.atomic():
            self._hide_software_notice()
            tl = self.timeline
            if not tl.frames:
                self._set_status(status.idle_status(self.job, self.robot, self.model))
                return
            ended = self.job is not None and self.job.status in TERMINAL_STATES
            if self.following:
                self.cursor = tl.duration
                if ended:  # the job ended while we followed it: stay on its last frame
                    self.playing = self.following = False
            elif self.playing:
                self.cursor = min(self.cursor + dt * SPEEDS.get(self.gui_speed.value, 1.0),
                                  tl.duration)
                if self.cursor >= tl.duration - 1e-9:
                    # Caught up: a job still going is followed live again; an ended one stops.
                    self.following = not ended
                    self.playing = not ended
            if self.cursor >= tl.duration - 1e-9:
                self._seek_end = ended and not self.playing
            before = self._shown
            self._show(tl.index_at(self.cursor))
            now = time.monotonic()
            # Following, the panel changes with every new frame (up to 10 a second); else, and
            # when nothing new arrives (a pause), every GUI_S (software WebGL pays for each).
            due = (self.following and self._shown != before) or now - self._gui_at >= GUI_S
            if self.playing and not due:
                return
            self._gui_at = now
            label = "Pause" if self.playing else "Play"
            if self.gui_play.label != label:
                self.gui_play.label = label
            top = max(0.1, round(tl.duration + 0.05, 1))
            if self.gui_time.max != top:
                self.gui_time.max = top
            self.gui_time.value = round(self.cursor, 1)
            frame = tl.frames[self._shown]
            step = "before the first step" if frame.step_index is None \
                else f"step {frame.step_index + 1}"
            # t is the job's simulated clock (the frame's), the one the monitor and the API
            # show; the slider runs on playback time, which skips the clock's jumps.
            self._set_status(f"frame {self._shown + 1} of {len(tl.frames)} · {step} · "
                             f"t = {frame.sim_time:.1f} s of {tl.frames[-1].sim_time:.1f} s "
                             f"simulated · "
                             f"{self._mode(frame, tl.duration - tl.times[self._shown])}")

    def _mode(self, frame: Frame, behind_s: float) -> str:
        return status.mode(self.job, self.playing, self.following, frame, behind_s)

    @property
    def settled(self) -> bool:
        """Whether the tab's first moment is over: its scene sent and viser's notice hidden
        once (the monitor keeps the frame out of sight until then)."""
        return len(self._notice_hides) < len(NOTICE_HIDES_S)

    def _hide_software_notice(self) -> None:
        """Hide viser's software-WebGL notice (sent a few times, as it shows on mount)."""
        if not self._notice_hides or time.monotonic() - self._opened < self._notice_hides[0]:
            return
        self._notice_hides.pop(0)
        try:
            self.client._websock_connection.queue_message(  # no public API for a client's own
                RemoveNotificationMessage(SOFTWARE_NOTICE))
        except AttributeError:  # another viser version: the notice stays, nothing breaks
            self._notice_hides.clear()

    def _set_status(self, text: str) -> None:
        if self.gui_status.content != text:
            self.gui_status.content = text

    def _show(self, index: int) -> None:
        """Pose the robot and the parts as frame `index` has them."""
        if index == self._shown or self.model is None or not self.timeline.frames:
            return
        self._shown = index
        frame = self.timeline.frames[index]
        with self.client.atomic():
            self._pose_robot(frame.joints, frame.fingers)
            for pid, handle in self._parts.items():
                pose = frame.parts.get(pid)
                if handle.visible != (pose is not None):  # a part left out (and later placed)
                    handle.visible = pose is not None
                if pose is not None:
                    x, y, z, w = pose["quat"]
                    handle.position, handle.wxyz = tuple(pose["pos"]), (w, x, y, z)

    def _pose_robot(self, joints: list[float], fingers: list[float] | None = None) -> None:
        """Put every drawn link where these arm joint values (and the jaws' fingers) put it."""
        assert self.model is not None
        for link, (pos, quat) in self.model.link_poses(list(joints), fingers).items():
            handle = self._links.get(link)
            if handle is not None:
                handle.position, handle.wxyz = pos, quat
        if self._tools is not None:  # which tool is on, and the gripper's fingers
            self._tools.pose(fingers)
