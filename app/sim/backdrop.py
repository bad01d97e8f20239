"""The table as a camera sees it, drawn once and laid under every frame.

The table fills most of a camera's image, and TinyRenderer's cost is per covered pixel: two
thirds of a 640 x 480 frame's render time went to the table alone. It never moves, and without
shadows nothing changes how it looks, so a camera draws it once in a private pybullet client
holding only the table, and each frame renders the rest of the cell with the table hidden
(TinyRenderer skips a visual of alpha 0) and keeps, per pixel, whichever of the two is nearer.
That is the z-buffer's own rule, so the frame is the same, pixel for pixel (tested). With
shadows on (a harsh realism level) the camera renders everything as before.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
import pybullet as p

from app.sim.appearance import TableLook
from app.sim.world import add_table, dress_table

Grab = Callable[[int], tuple[np.ndarray, np.ndarray]]  # client id -> (rgb, z-buffer)
# Drawn tables this process kept, newest last: a cell without realism draws the same table
# from the same camera in every job.
_DRAWN: OrderedDict[tuple, tuple[np.ndarray, np.ndarray]] = OrderedDict()
DRAWN_KEPT = 4  # two cameras, two looks: with realism a job's camera is its own


class Backdrop:
    """The bodies of a cell that a camera may draw once (the table and its top): hidden in the
    cell's client while the rest renders, rebuilt alone in a private client by `build`."""

    def __init__(self, cid: int, bodies: list[int], build: Callable[[int], None], key: str):
        self.cid, self.bodies, self.build, self.key = cid, bodies, build, key
        # Each body's colour as built: restored after every frame.
        self._rgba = [tuple(p.getVisualShapeData(b, physicsClientId=cid)[0][7]) for b in bodies]

    def under(self, view: tuple, grab: Grab) -> tuple[np.ndarray, np.ndarray]:
        """A camera's frame (rgb, z-buffer): the cell without these bodies over them. `view`
        is everything that decides what the camera sees of them (pose, optics, light)."""
        table_rgb, table_z = self._drawn(view, grab)
        with self._hidden():
            rgb, zbuf = grab(self.cid)
        nearer = zbuf < table_z
        return np.where(nearer[..., None], rgb, table_rgb), np.minimum(zbuf, table_z)

    def _drawn(self, view: tuple, grab: Grab) -> tuple[np.ndarray, np.ndarray]:
        """These bodies alone as the camera sees them, drawn once per camera and look."""
        key = (self.key, *view)
        if key in _DRAWN:
            _DRAWN.move_to_end(key)
            return _DRAWN[key]
        private = p.connect(p.DIRECT)
        try:
            self.build(private)
            drawn = grab(private)
        finally:
            p.disconnect(private)
        for array in drawn:
            array.flags.writeable = False  # shared by every frame that lies over it
        _DRAWN[key] = drawn
        if len(_DRAWN) > DRAWN_KEPT:
            _DRAWN.popitem(last=False)
        return drawn

    @contextmanager
    def _hidden(self) -> Iterator[None]:
        """The bodies at alpha 0 (not drawn) for one render, then as they were."""
        for body, rgba in zip(self.bodies, self._rgba, strict=True):
            p.changeVisualShape(body, -1, rgbaColor=[*rgba[:3], 0.0], physicsClientId=self.cid)
        try:
            yield
        finally:
            for body, rgba in zip(self.bodies, self._rgba, strict=True):
                p.changeVisualShape(body, -1, rgbaColor=list(rgba), physicsClientId=self.cid)


def table_backdrop(cid: int, table: int, top: int | None, look: TableLook | None) -> Backdrop:
    """The cell's table (and the top a realism level lays on it) as a backdrop."""
    key = "plain" if look is None else f"{look.rgb}:" + (
        "untextured" if look.texture is None
        else hashlib.sha256(np.ascontiguousarray(look.texture).tobytes()).hexdigest())
    return Backdrop(cid, [table] + ([top] if top is not None else []),
                    lambda private: dress_table(private, add_table(private), look), key)
