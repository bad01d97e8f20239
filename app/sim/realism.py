"""The randomised work cell: every draw one cell makes from a realism level and seed.

The pieces live by what they randomise: app.sim.knobs (the table of levels, the validation of
scene_options.realism, the seeded streams), app.sim.sensor (the light and the camera model that
turns a perfect render into a sensor's frame), app.sim.appearance (part tints, the table's tint
and texture) and app.sim.clutter (distractors on the table). `Realism` ties them to one cell;
the names other packages use are importable from here too. Nothing here reads or feeds
perception: the sim builds bodies and renders with these draws, and the pipeline sees only the
frames.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from app.sim.appearance import TableLook, draw_table_look, in_any_range, names_of_hsv, tint_within
from app.sim.appearance import hsv_of as _hsv
from app.sim.clutter import (
    FOOTPRINT_MARGIN,
    OCCLUDER_GAP,
    ClutterItem,
    ClutterZone,
    footprint_distance,
    plan_clutter,
)
from app.sim.knobs import (
    KNOBS,
    LEVELS,
    MAX_SEED,
    Knob,
    ResolvedKnobs,
    parse_realism,
    table_markdown,
)
from app.sim.sensor import Sensor, depth_edges, kelvin_rgb, light_arguments

__all__ = ["FOOTPRINT_MARGIN", "KNOBS", "LEVELS", "MAX_SEED", "OCCLUDER_GAP", "ClutterItem",
           "ClutterZone", "Knob", "Realism", "Sensor", "TableLook", "_hsv",
           "depth_edges", "footprint_distance", "in_any_range", "kelvin_rgb", "names_of_hsv",
           "parse_realism", "plan_clutter", "table_markdown", "tint_within"]


class Realism(ResolvedKnobs):
    """A level, a seed and the resolved knobs; every draw the cell makes from them."""

    @classmethod
    def from_options(cls, options: Mapping[str, Any] | Realism | None) -> Realism:
        """From scene_options.realism (validated here again); None is level none."""
        if isinstance(options, Realism):
            return options
        if not options:
            return cls()
        clean = parse_realism(dict(options))
        level, seed = clean.pop("level"), clean.pop("seed")
        return cls(level, seed, clean)

    # light and camera -------------------------------------------------------------------

    def light(self) -> dict[str, Any] | None:
        """getCameraImage's light arguments, or None for the renderer's own defaults."""
        return light_arguments(self)

    def camera_error(self, view: str) -> tuple[np.ndarray, np.ndarray] | None:
        """(position shift in m, rotation vector in rad) of a camera against its nominal pose."""
        if not self.active("camera"):
            return None
        rng = self.rng("camera", view)
        u = rng.normal(size=(2, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        size = rng.uniform(0.0, 1.0, size=2)
        return (u[0] * size[0] * self.knobs["camera_shift_m"],
                u[1] * size[1] * math.radians(self.knobs["camera_tilt_deg"]))

    def sensor(self, view: str) -> Sensor | None:
        """The camera model of one view (light, colour and depth effects), or None."""
        if not (self.active("light") or self.active("colour") or self.active("depth")):
            return None
        return Sensor(self, view)

    # bodies -----------------------------------------------------------------------------

    def part_rgb(self, index: int, colour: str) -> tuple[int, int, int]:
        """The painted colour of the product's index-th part, inside its colour name."""
        return tint_within(colour, self.rng("part", index), float(self.knobs["part_tint"]))

    def table_look(self, size: int = 512) -> TableLook | None:
        """The table's tint and texture, or None for the plain nominal table."""
        if not self.active("table"):
            return None
        return draw_table_look(self.rng("table"), self.knobs["table_tint"],
                               float(self.knobs["table_texture"]), size)

    def clutter(self, zone: ClutterZone) -> list[ClutterItem]:
        """The distractors of this cell, placed in the zone."""
        count = int(self.knobs["clutter"])
        k = self.knobs
        if count <= 0 and not (k["clutter_occluder"] or k["clutter_target_colour"]):
            return []
        return plan_clutter(zone, self.rng("clutter"), count,
                            target_colour=bool(k["clutter_target_colour"]),
                            occluder=bool(k["clutter_occluder"]), tint=float(k["part_tint"]))
