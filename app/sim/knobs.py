"""The realism levels as data: what each knob does at each level, the validation of a job's
scene_options.realism, and the knobs a level and seed resolve to, with their seeded streams.

`KNOBS` is the one table of levels. A job asks for `{"level": ..., "seed": ..., <knob>: value}`
(scene_options.realism); every knob is 0 or False at `none`, which leaves the cell exactly as
it was before realism existed. Everything random is drawn from the seed, each effect from its
own stream, so one override never reshuffles the other draws.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

LEVELS = ("none", "mild", "realistic", "harsh")
MAX_SEED = 2**63 - 1


@dataclass(frozen=True)
class Knob:
    """One randomised quantity: its group, what it does, its value per level, the override cap."""

    group: str
    what: str
    levels: tuple[Any, Any, Any, Any]  # none, mild, realistic, harsh
    limit: float | None = None  # largest override; None for on/off knobs


def _group(group: str, knobs: dict[str, tuple]) -> dict[str, Knob]:
    """The knobs of one group, each given as (what, levels[, limit])."""
    return {name: Knob(group, *spec) for name, spec in knobs.items()}


# The levels as data. Numbers are the spread of a seeded draw (a draw lies within +-value, or
# 0..value for one-sided effects) unless `what` says otherwise.
KNOBS: dict[str, Knob] = {
    # light (TinyRenderer's one directional light; nominal: from (-50, 30, 100), white,
    # ambient 0.6, diffuse 0.35, specular 0.05, no shadows)
    **_group("light", {
        "light_direction_deg": ("azimuth change (elevation half of it) of the light",
                                (0, 15, 35, 60), 90),
        "light_intensity": ("relative change of ambient and diffuse light",
                            (0, 0.1, 0.2, 0.35), 0.8),
        "light_contrast": ("ambient coefficient moved to diffuse (0..value): deeper side faces "
                           "and shadows", (0, 0.05, 0.15, 0.3), 0.5),
        "light_specular": ("specular coefficient added (0..value): glare on tops",
                           (0, 0.02, 0.08, 0.2), 0.5),
        "light_kelvin": ("colour temperature change from 6500 K", (0, 700, 1800, 3000), 4000),
        # Hard shadows of one directional light are harsh; a cell under ceiling lights has
        # soft ones. TinyRenderer's shadow pass also costs as much as the frame itself.
        "shadows": ("the light casts hard shadows (a second render pass: twice the render "
                    "time)", (False, False, False, True)),
    }),
    # colour sensor (post-processing of the rendered RGB)
    **_group("colour", {
        "read_noise": ("sensor read noise, sigma in grey levels", (0, 1.0, 2.0, 4.0), 30),
        "shot_noise": ("photon noise, sigma = value * sqrt(grey level)", (0, 0.15, 0.3, 0.5),
                       3),
        "exposure_stops": ("exposure error, stops (gain 2**draw)", (0, 0.1, 0.3, 0.6), 2),
        "white_balance": ("red and blue gain errors, relative", (0, 0.03, 0.08, 0.18), 0.5),
        "blur_px": ("defocus blur, Gaussian sigma in pixels (half..value)", (0, 0.4, 0.7, 1.2),
                    5),
        "vignetting": ("brightness lost at the image corners (exact, not drawn)",
                       (0, 0.08, 0.2, 0.35), 0.9),
        "jpeg_loss": ("100 minus the JPEG quality the frame is compressed at (0: none; exact)",
                      (0, 5, 15, 40), 90),
    }),
    # depth (post-processing of the metric depth; missing pixels are NaN, inf stays 'nothing')
    **_group("depth", {
        "depth_noise_m": ("depth noise sigma at 1 m, growing with z**2 (exact)",
                          (0, 0.0005, 0.0015, 0.004), 0.05),
        "depth_step_m": ("depth quantisation step at 1 m (in disparity, so it grows with z**2; "
                         "exact)", (0, 0.0005, 0.001, 0.002), 0.05),
        "depth_edge_px": ("width of the band around depth jumps where returns go missing "
                          "(exact)", (0, 1, 2, 3), 10),
        "depth_edge_drop": ("share of that band that goes missing (exact)", (0, 0.3, 0.6, 0.9),
                            1),
        "depth_dropout": ("share of all pixels missing at random (exact)",
                          (0, 0.001, 0.005, 0.02), 0.5),
    }),
    # camera pose against its nominal (what the ArUco marker is there to absorb)
    **_group("camera", {
        "camera_shift_m": ("camera position error, metres (0..value)", (0, 0.002, 0.005, 0.01),
                           0.05),
        "camera_tilt_deg": ("camera rotation error, degrees (0..value)", (0, 0.2, 0.5, 1.0), 5),
    }),
    # table and parts
    **_group("table", {
        "table_tint": ("table colour change, share of the safe neutral band", (0, 0.4, 0.7, 1.0),
                       1),
        "table_texture": ("contrast of a generated wood or laminate texture, grey levels (0: "
                          "plain; exact)", (0, 0, 12, 25), 40),
    }),
    **_group("parts", {
        "part_tint": ("part colour change within its colour name, share of +-6 hue, +-40 "
                      "saturation and value", (0, 0.3, 0.6, 1.0), 1),
    }),
    # clutter: static distractor boxes outside the product, deposit, marker and arm paths
    **_group("clutter", {
        "clutter": ("distractor objects on the table (exact)", (0, 2, 4, 6), 12),
        "clutter_target_colour": ("one distractor has a removable part's colour",
                                  (False, False, True, True)),
        "clutter_occluder": ("one distractor stands in front of the product and hides part of "
                             "it from the camera", (False, False, False, True)),
    }),
}


def _stream(*keys: object) -> list[int]:
    """Stable integers for a named random stream (hash() varies between processes)."""
    return [k if isinstance(k, int) else zlib.crc32(str(k).encode()) for k in keys]


def parse_realism(value: object) -> dict[str, Any]:
    """Validate scene_options.realism; the normalised options, or ValueError saying why."""
    where = "scene_options.realism"
    if not isinstance(value, dict):
        raise ValueError(f'{where} is an object {{"level": ..., "seed": int, ...knobs}}')
    level = value.get("level")
    if level not in LEVELS:
        raise ValueError(f"{where}.level must be one of {', '.join(LEVELS)}, not {level!r}")
    seed = value.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ValueError(f"{where}.seed must be an integer from 0 to 2**63 - 1")
    unknown = sorted(set(value) - {"level", "seed"} - set(KNOBS))
    if unknown:
        raise ValueError(f"{where} has unknown knobs {unknown}; knobs: {', '.join(KNOBS)}")
    out: dict[str, Any] = {"level": level, "seed": seed}
    for name in (k for k in KNOBS if k in value):
        knob, given = KNOBS[name], value[name]
        if knob.limit is None:
            if not isinstance(given, bool):
                raise ValueError(f"{where}.{name} must be true or false")
            out[name] = given
            continue
        if (isinstance(given, bool) or not isinstance(given, int | float)
                or not 0 <= given <= knob.limit):
            raise ValueError(f"{where}.{name} must be a number from 0 to {knob.limit:g}")
        out[name] = float(given)
    return out


def table_markdown() -> str:
    """KNOBS as a markdown table (for docs/products.md)."""
    rows = ["| knob | what | " + " | ".join(LEVELS) + " |", "|---|---|" + "---|" * len(LEVELS)]
    for name, k in KNOBS.items():
        cells = ["off" if v is False else "on" if v is True else f"{v:g}" for v in k.levels]
        rows.append(f"| `{name}` | {k.group}: {k.what} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


class ResolvedKnobs:
    """A level, a seed and the knobs they resolve to (overrides applied); the seeded stream
    of each effect."""

    def __init__(self, level: str = "none", seed: int = 0,
                 overrides: Mapping[str, Any] | None = None):
        self.level, self.seed = level, seed
        index = LEVELS.index(level)
        self.knobs: dict[str, Any] = {n: k.levels[index] for n, k in KNOBS.items()}
        self.knobs.update(overrides or {})

    def active(self, group: str) -> bool:
        """Whether any knob of a group is on (non-zero or True)."""
        return any(self.knobs[n] for n, k in KNOBS.items() if k.group == group)

    def rng(self, *stream: object) -> np.random.Generator:
        """The seeded generator of one named stream."""
        return np.random.default_rng(_stream(self.seed, *stream))
