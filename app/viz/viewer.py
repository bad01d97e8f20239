"""The 3D view: a viser server hosted by the API process, drawing jobs from their stored frames.

A browser picks its job with the websocket path: the monitor embeds
`http://HOST:PORT/?websocket=ws://HOST:PORT/job/<job id>` (app.viz.urls.viewer_url); without a
job in the path a tab opens on the newest job. Each tab can switch jobs with its own selector.
`/robot/<name>` instead shows that robot at home in its cell, with no job (the robots page), and
the tool-down workspace of its newest dry run in this process.
One background thread polls the store for every tab (every POLL_S) and advances their playback
clocks (every TICK_S, and at once when a followed job has a new frame).
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from collections.abc import Callable
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs

import viser

from app import trust
from app.config import Settings
from app.jobs.intake import find_product, robot_library
from app.jobs.options import SceneOptions
from app.store import keys
from app.store import queries as q
from app.store.db import Database
from app.store.tables import Job
from app.viz.cell import Layout, layout
from app.viz.kinematics import RobotModel
from app.viz.session import Session
from app.viz.urls import JOB_PATH, ROBOT_PATH

TICK_S = 0.1  # playback and redraw period
# How often each tab looks for new frames: a look at the newest seq (one index lookup), rows
# only when there are new ones, and a followed tab redraws at once instead of at its next tick.
POLL_S = 0.025
JOBS_S = 2.0  # how often the job selectors are refreshed


class Viewer:
    """Owns the viser server, one Session per connected tab, and the loop that feeds them."""

    def __init__(self, db: Database, settings: Settings,
                 workspaces: Callable[[str], dict | None] | None = None):
        self.db = db
        # The tool-down workspace of a robot's newest dry run in this process, by name (the
        # API's reports, app/api/dry_runs.py): a robot's tab draws it. None: never drawn.
        self.workspaces = workspaces
        self.robots = robot_library(settings, db)  # the 3D view draws uploaded robots too
        self.settings = settings
        self.log = logging.getLogger(__name__)
        self.server: viser.ViserServer | None = None
        self.sessions: dict[int, Session] = {}
        self._models: dict[str, RobotModel] = {}
        self._layouts: dict[tuple[str, str, str], Layout] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        """The port the server listens on (viser moves up when the setting's port is taken)."""
        assert self.server is not None
        return self.server.get_port()

    def start(self) -> None:
        """Start the viser server on the configured host and port, and the feeding loop."""
        self.server = viser.ViserServer(host=self.settings.host, port=self.settings.viser_port,
                                        label="ACT-FLEX", verbose=False)
        self.server.scene.set_up_direction("+z")
        # No share button: sharing would reach out to a public relay; this view stays local.
        # A medium panel: with "small" the time slider was about 76 px wide.
        self.server.gui.configure_theme(control_width="medium", show_share_button=False,
                                        show_logo=False)
        # Software WebGL (no GPU) is the common case here: an environment map keeps it busy even
        # when nothing moves, and shadows double the cost of each frame. Plain lights instead.
        self.server.scene.configure_environment_map(None)
        self.server.scene.configure_default_lights(cast_shadow=False)
        self.server.scene.add_light_hemisphere("/lights/sky", intensity=1.2)
        # viser's own connect callbacks run only after the tab's first camera message; the
        # transport's run at the handshake, before any scene data goes out.
        self.server._websock_server.on_client_connect(self._screen)  # type: ignore[union-attr]
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._thread = threading.Thread(target=self._run, name="viewer", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop and the server; release the kinematics clients."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5)
        if self.server is not None:
            self.server.stop()
        with self._lock:
            for model in self._models.values():
                model.close()
            self._models.clear()

    def layout(self, job: Job) -> Layout:
        """The static cell of a job (robot, product, placement, realism)."""
        return self._layout(job.robot, job.scene, job.placement or {},
                            SceneOptions.of(job).realism)

    def robot_layout(self, robot: str) -> Layout:
        """The cell a robot's dry run builds first: its first product at the nominal
        placement (the small device for a robot with a cell of its own, else SB)."""
        own_cell = self.robots.load(robot).product_origin is not None
        return self._layout(robot, "DEVICE" if own_cell else "SB", {}, {})

    def _layout(self, robot: str, scene: str, placement: dict, realism: dict) -> Layout:
        """A cell's drawing, built once per combination."""
        key = (robot, scene, json.dumps(placement, sort_keys=True),
               json.dumps(realism, sort_keys=True))
        with self._lock:
            cached = self._layouts.get(key)
        if cached is None:
            cached = layout(find_product(self.db, scene), self.robots.load(robot), placement,
                            realism=realism)
            with self._lock:
                self._layouts[key] = cached
        return cached

    def robot_model(self, robot: str) -> RobotModel:
        """The forward-kinematics model of a robot template, built once."""
        with self._lock:
            if robot not in self._models:
                self._models[robot] = RobotModel(self.robots.load(robot))
            return self._models[robot]

    def robot_workspace(self, robot: str) -> dict | None:
        """The tool-down workspace of the robot's newest dry run here, or None."""
        return self.workspaces(robot) if self.workspaces is not None else None

    # --- clients -----------------------------------------------------------------------------

    async def _screen(self, conn: Any) -> None:
        """Close a websocket the API's rules refuse (1008) before viser sends it anything."""
        socket = self.server._websock_server._live_connections.get(  # type: ignore[union-attr]
            conn.client_id)
        if socket is None:
            return
        refused = await asyncio.to_thread(self._refusal, socket.request)
        if refused:
            self.log.warning("viewer: refused a websocket: %s", refused)
            await socket.close(1008, refused[:120])

    def _connect(self, client: viser.ClientHandle) -> None:
        robot = self._requested(client, ROBOT_PATH)
        if robot is not None:
            self._connect_robot(client, robot)
            return
        job_id = self._requested(client, JOB_PATH)
        if job_id is None:
            newest = q.list_jobs(self.db, limit=1)
            job_id = newest[0].id if newest else None
        try:
            session = Session(client, self, job_id, folded=self._folded(client))
        except Exception:  # an unknown job id in the path: open with none rather than fail
            self.log.exception("viewer: cannot open job %s", job_id)
            session = Session(client, self, None, folded=self._folded(client))
        session.set_jobs(q.list_jobs(self.db, limit=30))
        with self._lock:
            self.sessions[client.client_id] = session

    def _folded(self, client: viser.ClientHandle) -> bool:
        """Whether the page asked for the panel folded (`?panel=folded` on the websocket path:
        the monitor does on a narrow screen, where the open panel hid most of the cell)."""
        request = self._handshake(client)
        query = parse_qs(request.path.partition("?")[2]) if request is not None else {}
        return query.get("panel") == ["folded"]

    def _connect_robot(self, client: viser.ClientHandle, robot: str) -> None:
        """A tab that shows one robot at home; it may still pick a job from its selector."""
        session = Session(client, self, None, folded=self._folded(client))
        try:
            session.show_robot(robot)
        except Exception:  # an unknown robot in the path: an empty view rather than none
            self.log.exception("viewer: cannot show robot %s", robot)
        session.set_jobs(q.list_jobs(self.db, limit=30))
        with self._lock:
            self.sessions[client.client_id] = session

    def tabs_showing(self, job_id: str | None, robot: str | None) -> int:
        """How many tabs have drawn this job, or this robot at home (a tab counts once its
        scene went out and its first moment is over: `Session.settled`)."""
        with self._lock:
            sessions = list(self.sessions.values())
        return sum(1 for s in sessions if s.settled and (
            (job_id is not None and s.job is not None and s.job.id == job_id)
            or (robot is not None and s.robot == robot)))

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self.sessions.pop(client.client_id, None)

    def _handshake(self, client: viser.ClientHandle) -> Any:
        """The websocket's opening request (path and headers), or None if it is gone."""
        try:
            # viser does not expose the handshake; its connection object keeps the request.
            live = self.server._websock_server._live_connections  # type: ignore[union-attr]
            return live[client.client_id].request
        except (AttributeError, KeyError):
            return None

    def _refusal(self, request: Any) -> str | None:
        """Why this websocket may not see jobs (the API's Host, Origin and key rules), or None."""
        headers = request.headers
        if not trust.host_allowed(headers.get("Host"), self.settings, None):
            return f"Host {headers.get('Host')!r} is not this service"
        if not trust.viewer_origin_allowed(headers.get("Origin"), self.settings):
            return f"Origin {headers.get('Origin')!r} is not this service"
        if keys.closed(self.db):
            cookie = SimpleCookie(headers.get("Cookie") or "")
            morsel = cookie.get(trust.KEY_COOKIE)
            if morsel is None or keys.find_key(self.db, morsel.value) is None:
                return "no valid API key in the session cookie"
        return None

    def _requested(self, client: viser.ClientHandle, prefix: str) -> str | None:
        """What the client's websocket path names after `prefix` (`/job/<id>`,
        `/robot/<name>`), if it starts so."""
        request = self._handshake(client)
        if request is None:
            return None
        path = request.path.partition("?")[0]
        if not path.startswith(prefix):
            return None
        return path[len(prefix):].strip("/") or None

    # --- the loop ----------------------------------------------------------------------------

    def _run(self) -> None:
        last_jobs = time.monotonic()
        ticked: dict[int, float] = {}  # client id -> when its session last ticked
        while not self._stop.wait(POLL_S):
            now = time.monotonic()
            with self._lock:
                sessions = list(self.sessions.values())
            jobs = None
            if now - last_jobs >= JOBS_S and sessions:
                jobs, last_jobs = q.list_jobs(self.db, limit=30), now
            for session in sessions:
                key = session.client.client_id
                try:
                    if jobs is not None:
                        session.set_jobs(jobs)
                    fresh = session.poll(now)
                    last = ticked.setdefault(key, now)
                    if (fresh and session.following) or now - last >= TICK_S:
                        session.tick(now - last)
                        ticked[key] = now
                except Exception:  # one broken tab (or a closed socket) must not stop the others
                    self.log.exception("viewer: session %s failed", key)
            for key in set(ticked) - {s.client.client_id for s in sessions}:
                del ticked[key]
