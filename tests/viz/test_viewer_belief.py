"""The 3D view's believed parts: a rehearsal's boxes in the world frame, and drawn translucent
in a job's viser session beside the real parts (a real job, a real websocket)."""

from __future__ import annotations

import asyncio
import re
import socket
import threading
import time

import msgspec
import numpy as np
import pytest
import trimesh
import viser
import websockets

from app.bench.inprocess import run_one
from app.config import Settings
from app.llm.registry import build_registry
from app.sim.cad import render_exploded
from app.sim.products import SB
from app.sim.robot import load_template
from app.store import queries as q
from app.store.db import open_database
from app.vision.colors import COLOR_RGB
from app.viz.belief import OPACITY, world_boxes
from app.viz.viewer import Viewer

BOX_NODE = re.compile(r"^/job/belief/b\d+$")


def world_extents(size, wxyz) -> np.ndarray:
    """The full extents along the world axes of a box of `size` turned by `wxyz`."""
    rot = trimesh.transformations.quaternion_matrix(wxyz)[:3, :3]
    return np.abs(rot) @ np.asarray(size)


@pytest.mark.parametrize("robot, footprint, centre, extents", [
    ("panda", [[0.2, -0.52], [0.3, -0.48]], (0.25, -0.5), (0.10, 0.04)),
    # Its base stands at (0, -0.22) turned -90 degrees (-1.5708 rad): base x is world -y.
    ("uarm_swift_pro", [[0.2, -0.02], [0.3, 0.02]], (0.0, -0.47), (0.04, 0.10)),
])
def test_a_believed_box_stands_on_the_table_over_its_footprint(robot, footprint, centre,
                                                                extents):
    record = {"part": "the blue lid", "color": "blue", "footprint": footprint,
              "top_m": 0.125, "pixels": 900}
    (box,) = world_boxes([record], load_template(robot))
    assert box.name == "the blue lid" and box.rgb == COLOR_RGB["blue"]
    assert box.position == pytest.approx((*centre, 0.0625), abs=1e-5)
    assert world_extents(box.size, box.wxyz) == pytest.approx((*extents, 0.125), abs=1e-5)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('belief') / 'store.db'}"
    settings = Settings(database_url=url, workers=0, viser_port=free_port())
    db = open_database(url)
    yield db, settings
    db.dispose()


def open_tab(viewer: Viewer, job_id: str, closing: threading.Event) -> threading.Thread:
    """A websocket that opens this job's view as a browser tab does, reading what it is sent
    until `closing` is set."""
    camera = {"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0],
              "position": [1.0, -1.0, 1.0], "fov": 0.8, "near": 0.01, "far": 100.0,
              "image_height": 480, "image_width": 640, "look_at": [0.0, 0.0, 0.0],
              "up_direction": [0.0, 0.0, 1.0]}

    async def tab() -> None:
        url = f"ws://127.0.0.1:{viewer.port}/job/{job_id}"
        async with websockets.connect(url, subprotocols=[f"viser-v{viser.__version__}"],
                                      max_size=None) as ws:
            # viser opens a client's session only after its first camera message.
            await ws.send(msgspec.msgpack.encode(camera))
            while not closing.is_set():
                try:
                    await asyncio.wait_for(ws.recv(), timeout=0.2)
                except TimeoutError:
                    pass

    thread = threading.Thread(target=lambda: asyncio.run(tab()), daemon=True)
    thread.start()
    return thread


def belief_boxes(session, want: int, timeout: float = 15.0, colors: list | None = None) -> dict:
    """The session's believed-box nodes, once there are `want` of them (in `colors`, when
    given: boxes are replaced one by one, so the count alone can catch an old one)."""
    deadline = time.monotonic() + timeout
    while True:
        nodes = {name: h for name, h in session.client.scene._handle_from_node_name.items()
                 if BOX_NODE.match(name)}
        shown = [tuple(h.color) for _, h in sorted(nodes.items())]
        if (len(nodes) == want and (colors is None or shown == colors)) \
                or time.monotonic() > deadline:
            return nodes
        time.sleep(0.1)


def wait_session(viewer: Viewer, timeout: float = 15.0):
    deadline = time.monotonic() + timeout
    while not viewer.sessions and time.monotonic() < deadline:
        time.sleep(0.05)
    return next(iter(viewer.sessions.values()))


def test_a_rehearsed_job_shows_its_believed_parts_in_its_3d_view(store):
    db, settings = store
    run = run_one(db, settings, build_registry(settings), "SB", {},
                  pipeline={"rehearse": True, "memory": False})
    assert run["status"] == "succeeded", (run["reason"], run["error"])
    rehearsals = [e.data["rehearsal"] for e in q.events_after(db, run["id"], 0, 10_000)
                  if e.type == "step.rehearsal"]
    newest = rehearsals[-1]["believed"]
    assert rehearsals and len(newest) >= 2

    viewer = Viewer(db, settings)
    viewer.start()
    closing = threading.Event()
    try:
        tab = open_tab(viewer, run["id"], closing)
        session = wait_session(viewer)
        nodes = belief_boxes(session, len(newest))
        assert len(nodes) == len(newest)
        drawn = sorted(nodes.items())
        assert [tuple(h.color) for _, h in drawn] == [COLOR_RGB[b["color"]] for b in newest]
        assert all(h.opacity == pytest.approx(OPACITY) for _, h in drawn)
        labels = session.client.scene._handle_from_node_name
        assert [labels[f"{name}/label"].text for name, _ in drawn] == [
            b["part"] for b in newest]
        expected = world_boxes(newest, load_template("panda"))
        assert np.allclose([h.position for _, h in drawn], [b.position for b in expected])

        # The checkbox hides the whole layer; a newer rehearsal replaces the boxes.
        session.gui_belief.value = False
        assert session._layers["belief"].visible is False
        session.gui_belief.value = True
        lone = {**newest[0], "part": "the red part", "color": "red"}
        q.add_job_event(db, run["id"], "step.rehearsal",
                        {"step": 1, "rehearsal": {"believed": [lone]}})
        nodes = belief_boxes(session, 1, colors=[COLOR_RGB["red"]])
        assert [tuple(h.color) for h in nodes.values()] == [COLOR_RGB["red"]]

        # A job without rehearsal shows nothing of the kind.
        plain = q.create_job(db, cad_bytes=render_exploded(SB), media_type="image/png",
                             task=SB.task, robot="panda", scene="SB", placement={},
                             models={}).id
        session.load(plain)
        time.sleep(1.0)  # a few polls of its events
        assert belief_boxes(session, 0, timeout=0) == {}
    finally:
        closing.set()
        tab.join(5)
        viewer.stop()
