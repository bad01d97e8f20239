"""One browser tab of the 3D view: the job it shows, that job's cell in its scene, and the
playback controls (job selector, time slider, play/pause, speed, layers).

Everything is drawn in the client's own scene (`client.scene`), so two tabs can show two jobs.
The viewer's loop calls `poll` (new frames and step results from the store) and `tick` (advance
the playback clock, redraw the robot and parts when the shown frame changes). A tab may show a
robot instead of a job (`show_robot`): its cell, and the arm at its home joints, unmoving.
"""

from __future__ import annotations

import io
import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p
import viser
from PIL import Image
from viser._messages import RemoveNotificationMessage

from app.sim.gripper import CUP_RADIUS
from app.store import queries as q
from app.store.outcome import job_outcome, step_labels
from app.store.tables import TERMINAL_STATES, Job, Step
from app.viz import belief, cell
from app.viz.kinematics import RobotModel, Visual
from app.viz.meshes import mesh_glb
from app.viz.timeline import Frame, Timeline

if TYPE_CHECKING:
    from app.viz.viewer import Viewer

ROOT = "/job"
SPEEDS = {"0.5x": 0.5, "1x": 1.0, "2x": 2.0, "4x": 4.0}
KEYPOINT_RGB = (230, 0, 230)
# One colour per step for the tool path (step None: before the first step).
PATH_RGB = [(20, 110, 230), (230, 120, 20), (30, 160, 80), (200, 40, 160), (120, 80, 200),
            (20, 170, 180), (180, 150, 20)]
JOB_REFRESH_S = 0.5  # how often the job row and its steps are re-read (pause, stop, cancel)
# While playing, the robot moves every tick but the panel (status, slider) only this often:
# re-rendering the panel costs a software-WebGL browser more than moving the meshes.
GUI_S = 0.5
# Viser's notice that WebGL runs in software: true on most machines here, and it covers the
# top left of the embedded view; hidden a few times in the first seconds (it shows on mount).
SOFTWARE_NOTICE = "webgl-software-rendering"
NOTICE_HIDES_S = (0.5, 1.5, 3.0, 6.0)
LIVE_STATES = ("queued", "running")
STILL_S = 1.0  # a newest frame older than this: the worker is not moving anything


def short(job_id: str) -> str:
    """The first 8 characters of a job id: what the monitor shows too."""
    return job_id[:8]


class Session:
    """The 3D view of one job for one connected client."""

    def __init__(self, client: viser.ClientHandle, viewer: Viewer, job_id: str | None):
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
        self._opened = time.monotonic()
        self._notice_hides = list(NOTICE_HIDES_S)
        self._shown = -1  # index of the frame drawn
        self._gui_at = 0.0  # when the panel was last updated (monotonic s)
        self._job_checked = 0.0
        self._seek_end = False  # a finished job opens on its last frame
        self._links: dict[int, Any] = {}
        self._parts: dict[str, Any] = {}
        self._keypoints: set[int] = set()
        self._path_counts: dict[int | None, int] = {}
        self._frame_sha: str | None = None
        self._frustum: Any = None
        self._root: Any = None
        self._layers: dict[str, Any] = {}  # "path", "keypoints", "belief": frames that group them
        self._believed: list[Any] = []  # the boxes of the newest rehearsal drawn
        self._event_seq = 0  # the job's events read so far (for its rehearsals)
        self._ids: dict[str, str] = {}  # dropdown option -> job id
        self._build_gui()
        # From the front right, so the product (y -0.5), the robot (0, 0) and the deposit (y 0.7)
        # all show, left of the control panel.
        client.camera.position = (1.15, -1.0, 0.85)
        client.camera.look_at = (0.25, 0.15, 0.2)
        if job_id:
            self.load(job_id)

    # --- GUI ---------------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui = self.client.gui
        self.gui_title = gui.add_markdown("**ACT-FLEX** 3D view: no job selected")
        self.gui_job = gui.add_dropdown("Job", ("(none)",), initial_value="(none)",
                                        hint="jobs, newest first")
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
        placement), with no job: what its dry run checks the home pose in."""
        layout = self.viewer.robot_layout(name)
        model = self.viewer.robot_model(name)
        with self._lock:
            self.job, self.robot = None, name
            self._new_scene(model, layout)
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
        self._links, self._parts, self._keypoints = {}, {}, set()
        self._path_counts, self._frame_sha = {}, None
        self._believed, self._event_seq = [], 0
        self._draw_cell(layout)
        self._draw_robot()
        self._draw_parts(layout)

    def _title(self) -> str:
        job = self.job
        if job is None and self.robot is not None:
            return f"**Robot `{self.robot}`** at home in its cell (no job)"
        if job is None:
            return "**ACT-FLEX** 3D view: no job selected"
        status = job_outcome(job.status, self.steps,
                             (job.result or {}).get("left_in_place"))["label"]
        return (f"**Job `{short(job.id)}`**: {job.scene} on {job.robot}, "
                f"**{status}**{f' ({job.reason})' if job.reason else ''}")

    def _draw_cell(self, layout: cell.Layout) -> None:
        scene = self.client.scene
        for box in layout.fixtures:
            scene.add_box(f"{ROOT}/cell/{box.name}", color=box.rgb, dimensions=box.size,
                          position=box.position, wxyz=box.wxyz, cast_shadow=False)
        pos, quat = layout.marker
        scene.add_image(f"{ROOT}/cell/marker", cell.marker_image(), cell.MARKER_SIDE,
                        cell.MARKER_SIDE, position=pos, wxyz=quat, cast_shadow=False)
        eye, quat = layout.camera
        self._frustum = scene.add_camera_frustum(
            f"{ROOT}/cell/camera", fov=layout.camera_fov, aspect=layout.camera_aspect,
            scale=0.12, thickness=0.006, color=(40, 40, 40), position=eye, wxyz=quat)
        scene.add_label(f"{ROOT}/cell/camera/label", "camera", position=(0.0, -0.05, 0.0))
        dx, dy, _ = layout.deposit
        scene.add_label(f"{ROOT}/cell/deposit", "deposit", position=(dx, dy + 0.15, 0.06))

    def _draw_robot(self) -> None:
        assert self.model is not None
        scene = self.client.scene
        template = self.model.template
        for link in self.model.links:
            self._links[link] = scene.add_frame(f"{ROOT}/robot/link{link}", show_axes=False)
        for k, visual in enumerate(self.model.visuals):
            self._add_visual(f"{ROOT}/robot/link{visual.link}/v{k}", visual)
        # The vacuum cup: a cylinder from the tool link to the tool point, as the gripper has it.
        scene.add_cylinder(f"{ROOT}/robot/link{template.tool_link}/cup", radius=CUP_RADIUS,
                           height=template.tool_offset, color=(50, 50, 56),
                           position=(0.0, 0.0, template.tool_offset / 2))

    def _add_visual(self, name: str, v: Visual) -> None:
        scene = self.client.scene
        rgb = tuple(int(255 * c) for c in v.rgba[:3])
        kw: dict[str, Any] = {"position": v.position, "wxyz": v.wxyz}
        if v.mesh_file:
            try:
                scene.add_glb(name, mesh_glb(v.mesh_file, v.mesh_scale), **kw)
                return
            except Exception:  # a mesh trimesh cannot read still gets a stand-in below
                self.viewer.log.exception("cannot load mesh %s", v.mesh_file)
            scene.add_icosphere(name, radius=0.03, color=rgb, **kw)
        elif v.geometry == p.GEOM_BOX:
            scene.add_box(name, color=rgb, dimensions=v.dimensions[:3], **kw)
        elif v.geometry == p.GEOM_SPHERE:
            scene.add_icosphere(name, radius=v.dimensions[0], color=rgb, **kw)
        elif v.geometry in (p.GEOM_CYLINDER, p.GEOM_CAPSULE):  # along z, as URDF and viser
            length, radius = v.dimensions[0], v.dimensions[1]
            scene.add_frame(name, show_axes=False, **kw)
            scene.add_cylinder(f"{name}/body", radius=radius, height=length, color=rgb)
            if v.geometry == p.GEOM_CAPSULE:
                for end in (-1, 1):
                    scene.add_icosphere(f"{name}/end{end}", radius=radius, color=rgb,
                                        position=(0.0, 0.0, end * length / 2))

    def _draw_parts(self, layout: cell.Layout) -> None:
        # Until the first frame arrives, parts rest where the cell put them.
        for box in layout.parts:
            self._parts[box.name] = self.client.scene.add_box(
                f"{ROOT}/parts/{box.name}", color=box.rgb, dimensions=box.size,
                position=box.position, wxyz=box.wxyz)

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
                self._draw_path()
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
        template = self.model.template
        labels = step_labels(self.steps)  # "green cell 2": the monitor's names
        for step, label in zip(self.steps, labels, strict=True):
            if step.point_3d is None or step.index in self._keypoints:
                continue
            self._keypoints.add(step.index)
            world = template.to_world(step.point_3d)
            name = f"{ROOT}/keypoints/k{step.index}"
            self.client.scene.add_icosphere(name, radius=0.012, color=KEYPOINT_RGB,
                                            position=tuple(world.tolist()))
            # Stacked parts have keypoints a few cm apart: stagger the labels in height so
            # neighbouring steps' labels do not print over each other.
            self.client.scene.add_label(f"{name}/label", f"{step.index + 1}. {label}",
                                        position=(0.0, 0.0, 0.03 + 0.045 * (step.index % 4)))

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

    def _draw_path(self) -> None:
        scene = self.client.scene
        for step, segments in self.timeline.path_segments().items():
            if self._path_counts.get(step) == len(segments):
                continue
            self._path_counts[step] = len(segments)
            rgb = PATH_RGB[(step + 1 if step is not None else 0) % len(PATH_RGB)]
            scene.add_line_segments(f"{ROOT}/path/s{step}", points=segments.astype(np.float32),
                                    colors=rgb, thickness=0.004)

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
                self._set_status(self._idle_status())
                return
            status = self.job.status if self.job is not None else ""
            ended = status in TERMINAL_STATES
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
            self._set_status(f"frame {self._shown + 1} of {len(tl.frames)} · {step} · "
                             f"t = {tl.times[self._shown]:.1f} s of {tl.duration:.1f} s · "
                             f"{self._mode(frame, tl.duration - tl.times[self._shown])}")

    def _idle_status(self) -> str:
        """The status line before any frame: a job's first frames, a robot at home, or none."""
        if self.job is not None:
            return "waiting for scene frames"
        if self.robot is not None and self.model is not None:
            home = ", ".join(f"{v:.2f}" for v in self.model.template.home)
            return f"the arm at its home joints ({home} rad); pick a job to replay one"
        return "no job selected"

    def _mode(self, frame: Frame, behind_s: float) -> str:
        """What the shown frame is: live (and how far behind the worker), held, or a replay."""
        job = self.job
        status = job.status if job is not None else ""
        if status in TERMINAL_STATES:
            return f"replay ({status})" if self.playing else f"job {status}"
        if status == "paused":
            why = f", {job.reason}" if job is not None and job.reason else ""
            return f"job paused{why}: the arm holds still"
        if self.following:
            if status == "queued":
                return "live · queued"
            if not frame.wall:
                return "live"
            age = max(0.0, time.time() - frame.wall)
            # The worker records frames only while something moves: an old newest frame
            # means the arm is still (perceiving, planning), not that the view fell behind.
            if age > STILL_S:
                return f"live · no motion for {age:.0f} s"
            return f"live · {age:.1f} s behind the worker"
        return f"{behind_s:.1f} s behind live · Play catches up"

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
            self._pose_robot(frame.joints)
            for pid, handle in self._parts.items():
                pose = frame.parts.get(pid)
                if handle.visible != (pose is not None):  # a part left out (and later placed)
                    handle.visible = pose is not None
                if pose is not None:
                    x, y, z, w = pose["quat"]
                    handle.position, handle.wxyz = tuple(pose["pos"]), (w, x, y, z)

    def _pose_robot(self, joints: list[float]) -> None:
        """Put every drawn link where these arm joint values put it."""
        assert self.model is not None
        for link, (pos, quat) in self.model.link_poses(list(joints)).items():
            handle = self._links.get(link)
            if handle is not None:
                handle.position, handle.wxyz = pos, quat
