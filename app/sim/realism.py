"""The randomised work cell: what each realism knob does at each level, seeded draws of them,
and the camera model that turns a perfect render into a sensor's frame.

`KNOBS` is the one table of levels. A job asks for `{"level": ..., "seed": ..., <knob>: value}`
(scene_options.realism); every knob is 0 or False at `none`, which leaves the cell exactly as
it was before realism existed. Everything random is drawn from the seed, each effect from its
own stream, so one override never reshuffles the other draws and the same seed gives the same
frames byte for byte. Nothing here reads or feeds perception: the sim builds bodies and
renders with these draws, and the pipeline sees only the frames.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from app.vision.colors import COLOR_RGB, HSV_RANGES

LEVELS = ("none", "mild", "realistic", "harsh")
MAX_SEED = 2**63 - 1


@dataclass(frozen=True)
class Knob:
    """One randomised quantity: its group, what it does, its value per level, the override cap."""

    group: str
    what: str
    levels: tuple[Any, Any, Any, Any]  # none, mild, realistic, harsh
    limit: float | None = None  # largest override; None for on/off knobs


# The levels as data. Numbers are the spread of a seeded draw (a draw lies within +-value, or
# 0..value for one-sided effects) unless `what` says otherwise.
KNOBS: dict[str, Knob] = {
    # light (TinyRenderer's one directional light; nominal: from (-50, 30, 100), white,
    # ambient 0.6, diffuse 0.35, specular 0.05, no shadows)
    "light_direction_deg": Knob("light", "azimuth change (elevation half of it) of the light",
                                (0, 15, 35, 60), 90),
    "light_intensity": Knob("light", "relative change of ambient and diffuse light",
                            (0, 0.1, 0.2, 0.35), 0.8),
    "light_contrast": Knob("light", "ambient coefficient moved to diffuse (0..value): deeper "
                           "side faces and shadows", (0, 0.05, 0.15, 0.3), 0.5),
    "light_specular": Knob("light", "specular coefficient added (0..value): glare on tops",
                           (0, 0.02, 0.08, 0.2), 0.5),
    "light_kelvin": Knob("light", "colour temperature change from 6500 K", (0, 700, 1800, 3000),
                         4000),
    # Hard shadows of one directional light are harsh; a cell under ceiling lights has soft
    # ones. TinyRenderer's shadow pass also costs as much as the frame itself.
    "shadows": Knob("light", "the light casts hard shadows (a second render pass: twice the "
                    "render time)", (False, False, False, True)),
    # colour sensor (post-processing of the rendered RGB)
    "read_noise": Knob("colour", "sensor read noise, sigma in grey levels", (0, 1.0, 2.0, 4.0),
                       30),
    "shot_noise": Knob("colour", "photon noise, sigma = value * sqrt(grey level)",
                       (0, 0.15, 0.3, 0.5), 3),
    "exposure_stops": Knob("colour", "exposure error, stops (gain 2**draw)",
                           (0, 0.1, 0.3, 0.6), 2),
    "white_balance": Knob("colour", "red and blue gain errors, relative", (0, 0.03, 0.08, 0.18),
                          0.5),
    "blur_px": Knob("colour", "defocus blur, Gaussian sigma in pixels (half..value)",
                    (0, 0.4, 0.7, 1.2), 5),
    "vignetting": Knob("colour", "brightness lost at the image corners (exact, not drawn)",
                       (0, 0.08, 0.2, 0.35), 0.9),
    "jpeg_loss": Knob("colour", "100 minus the JPEG quality the frame is compressed at "
                      "(0: none; exact)", (0, 5, 15, 40), 90),
    # depth (post-processing of the metric depth; missing pixels are NaN, inf stays 'nothing')
    "depth_noise_m": Knob("depth", "depth noise sigma at 1 m, growing with z**2 (exact)",
                          (0, 0.0005, 0.0015, 0.004), 0.05),
    "depth_step_m": Knob("depth", "depth quantisation step at 1 m (in disparity, so it grows "
                         "with z**2; exact)",
                         (0, 0.0005, 0.001, 0.002), 0.05),
    "depth_edge_px": Knob("depth", "width of the band around depth jumps where returns go "
                          "missing (exact)", (0, 1, 2, 3), 10),
    "depth_edge_drop": Knob("depth", "share of that band that goes missing (exact)",
                            (0, 0.3, 0.6, 0.9), 1),
    "depth_dropout": Knob("depth", "share of all pixels missing at random (exact)",
                          (0, 0.001, 0.005, 0.02), 0.5),
    # camera pose against its nominal (what the ArUco marker is there to absorb)
    "camera_shift_m": Knob("camera", "camera position error, metres (0..value)",
                           (0, 0.002, 0.005, 0.01), 0.05),
    "camera_tilt_deg": Knob("camera", "camera rotation error, degrees (0..value)",
                            (0, 0.2, 0.5, 1.0), 5),
    # table and parts
    "table_tint": Knob("table", "table colour change, share of the safe neutral band",
                       (0, 0.4, 0.7, 1.0), 1),
    "table_texture": Knob("table", "contrast of a generated wood or laminate texture, grey "
                          "levels (0: plain; exact)", (0, 0, 12, 25), 40),
    "part_tint": Knob("parts", "part colour change within its colour name, share of +-6 hue, "
                      "+-40 saturation and value", (0, 0.3, 0.6, 1.0), 1),
    # clutter: static distractor boxes outside the product, deposit, marker and arm paths
    "clutter": Knob("clutter", "distractor objects on the table (exact)", (0, 2, 4, 6), 12),
    "clutter_target_colour": Knob("clutter", "one distractor has a removable part's colour",
                                  (False, False, True, True)),
    "clutter_occluder": Knob("clutter", "one distractor stands in front of the product and "
                             "hides part of it from the camera", (False, False, False, True)),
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
    """KNOBS as a markdown table (for the README)."""
    rows = ["| knob | what | " + " | ".join(LEVELS) + " |", "|---|---|" + "---|" * len(LEVELS)]
    for name, k in KNOBS.items():
        cells = ["off" if v is False else "on" if v is True else f"{v:g}" for v in k.levels]
        rows.append(f"| `{name}` | {k.group}: {k.what} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


# --- colours --------------------------------------------------------------------------------

def _hsv(rgb: tuple[int, int, int]) -> np.ndarray:
    """OpenCV HSV of one RGB colour (the convention of app.vision.colors)."""
    return cv2.cvtColor(np.uint8([[rgb]]), cv2.COLOR_RGB2HSV)[0, 0].astype(int)


def _rgb(hsv: np.ndarray) -> tuple[int, int, int]:
    px = cv2.cvtColor(np.uint8([[np.clip(hsv, 0, [179, 255, 255])]]), cv2.COLOR_HSV2RGB)[0, 0]
    return tuple(int(c) for c in px)  # type: ignore[return-value]


def names_of_hsv(hsv: np.ndarray) -> set[str]:
    """Every colour name whose HSV range holds this OpenCV HSV triple."""
    h, s, v = (int(c) for c in hsv)
    return {name for name, ranges in HSV_RANGES.items()
            if any(r[0] <= h <= r[1] and r[2] <= s <= r[3] and r[4] <= v <= r[5] for r in ranges)}


# How far inside its name a tinted colour must stay, so shading alone does not tip it over.
TINT_MARGIN = (2, 10, 10)
TINT_SPAN = (6, 40, 40)  # hue, saturation, value at part_tint 1


def tint_within(name: str, rng: np.random.Generator, strength: float) -> tuple[int, int, int]:
    """The colour `name` varied by up to `strength` x TINT_SPAN, still inside its HSV name
    (and no other), with TINT_MARGIN to spare; the nominal colour if no draw fits."""
    nominal = COLOR_RGB[name]
    draws = rng.uniform(-1.0, 1.0, size=(8, 3))  # always 8, so other streams never shift
    if strength <= 0:
        return nominal
    base, names = _hsv(nominal), names_of_hsv(_hsv(nominal))
    for d in draws:
        hsv = base + np.rint(d * np.multiply(TINT_SPAN, strength)).astype(int)
        hsv[0] %= 180
        if not (0 <= hsv[1] <= 255 and 0 <= hsv[2] <= 255):
            continue
        rgb = _rgb(hsv)
        got = _hsv(rgb)  # the round trip through 8-bit RGB is what the renderer paints
        probes = [got] + [np.where(np.arange(3) == k, (got + sign * np.array(TINT_MARGIN)), got)
                          for k in range(3) for sign in (-1, 1)]
        for probe in probes:
            probe[0] %= 180
        if names_of_hsv(got) == names and all(names <= names_of_hsv(pr) for pr in probes):
            return rgb
    return nominal


def in_any_range(hsv_img: np.ndarray) -> np.ndarray:
    """Mask of the pixels of an OpenCV HSV image that some colour name would claim."""
    mask = np.zeros(hsv_img.shape[:2], bool)
    for ranges in HSV_RANGES.values():
        for h0, h1, s0, s1, v0, v1 in ranges:
            mask |= cv2.inRange(hsv_img, (h0, s0, v0), (h1, s1, v1)) > 0
    return mask


# The table's nominal colour (app.sim.world.TABLE_RGB) is (21, 40, 225) in OpenCV HSV. The
# band below keeps a tint neutral and warm, and outside every colour name's range.
TABLE_HSV = np.array([21, 40, 225])
TABLE_SPAN = (4, 14, 25)


# Degrees above the horizon the light stays within: TinyRenderer casts no shadows at all from a
# light below about 40 degrees (measured over the azimuths), so lower lights are not drawn.
LIGHT_ELEVATION = (45.0, 88.0)


def kelvin_rgb(kelvin: float) -> tuple[float, float, float]:
    """A light's colour at a colour temperature, normalised to white at 6500 K (a fit to the
    Planckian locus that is good to a few percent between 2000 and 12000 K)."""
    def raw(k: float) -> np.ndarray:
        t = k / 100.0
        r = 255.0 if t <= 66 else 329.7 * (t - 60) ** -0.1332
        g = 99.47 * math.log(t) - 161.1 if t <= 66 else 288.1 * (t - 60) ** -0.0755
        b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5 * math.log(t - 10) - 305.0)
        return np.clip([r, g, b], 1.0, 255.0)
    rgb = raw(kelvin) / raw(6500.0)
    return tuple(float(c) for c in rgb / rgb.max())  # type: ignore[return-value]


# --- clutter --------------------------------------------------------------------------------

# Everyday things found on a workbench, as boxes (full extents x, y, z in metres).
CLUTTER_KINDS: dict[str, tuple[float, float, float]] = {
    "mug": (0.08, 0.08, 0.09), "phone": (0.075, 0.15, 0.012), "screwdriver": (0.025, 0.19, 0.025),
    "tape": (0.09, 0.09, 0.045), "carton": (0.12, 0.08, 0.06), "block": (0.05, 0.05, 0.05),
}
FOOTPRINT_MARGIN = 0.07  # m between a distractor and the product's footprint
OCCLUDER_GAP = 0.01  # m between the occluder and the product's front
OCCLUDER_RISE = 0.05  # m the occluder stands above the product's top


@dataclass(frozen=True)
class ClutterItem:
    """A static distractor box: what it is, its size, centre, yaw and colour."""

    name: str
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    yaw: float
    rgb: tuple[int, int, int]
    role: str = "distractor"  # or "target_colour", "occluder"


@dataclass(frozen=True)
class ClutterZone:
    """Where the cell allows distractors: the product's footprint to keep clear of (and to
    stand in front of), circles and corridors to keep out of, and what the camera sees."""

    product_xy: tuple[float, float]
    product_half: tuple[float, float]  # footprint half extents in the product frame
    product_yaw: float
    product_top: float  # z of the product's highest top face
    camera_xy: tuple[float, float]
    visible: Callable[[tuple[float, float, float]], bool]  # a world point is in the image
    keep_out: list[tuple[tuple[float, float], float]] = field(default_factory=list)
    corridors: list[tuple[tuple[float, float], tuple[float, float], float]] = \
        field(default_factory=list)  # segment ends and half width: the arm's reach paths
    target_colours: list[str] = field(default_factory=list)  # colours of removable parts
    product_colours: list[str] = field(default_factory=list)


def footprint_distance(xy: np.ndarray, centre: tuple[float, float],
                       half: tuple[float, float], yaw: float) -> float:
    """Distance (m) from a point to a footprint rectangle (centre, half extents, yaw); 0 inside."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = np.asarray(xy, float)[:2] - np.asarray(centre, float)
    local = np.abs([c * d[0] + s * d[1], -s * d[0] + c * d[1]]) - np.asarray(half, float)
    return float(np.linalg.norm(np.maximum(local, 0.0)))


def _segment_distance(xy: np.ndarray, a: tuple[float, float], b: tuple[float, float]) -> float:
    a_, b_ = np.asarray(a, float), np.asarray(b, float)
    ab = b_ - a_
    t = 0.0 if not ab.any() else float(np.clip(np.dot(xy - a_, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(xy - (a_ + t * ab)))


def _corners(xy: np.ndarray, size: tuple[float, float, float],
             yaw: float) -> list[tuple[float, float, float]]:
    """The eight corners of a box standing on the table."""
    c, s = math.cos(yaw), math.sin(yaw)
    out = []
    for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        x, y = dx * size[0] / 2, dy * size[1] / 2
        out += [(float(xy[0] + c * x - s * y), float(xy[1] + s * x + c * y), z)
                for z in (0.0, size[2])]
    return out


def _occluder(zone: ClutterZone, side_sign: float, offset: float,
              rgb: tuple[int, int, int]) -> ClutterItem:
    """A tall box just in front of the product (towards the camera), `offset` of its half
    width off the centre line to one side, so it hides a front corner of the product while
    the top centres stay clear for the cup."""
    towards = np.subtract(zone.camera_xy, zone.product_xy)
    towards /= max(float(np.linalg.norm(towards)), 1e-9)
    side = np.array([-towards[1], towards[0]])
    c, s = math.cos(zone.product_yaw), math.sin(zone.product_yaw)
    axes = (np.array([c, s]), np.array([-s, c]))
    reach = sum(abs(float(np.dot(towards, ax))) * h for ax, h in zip(axes, zone.product_half,
                                                                      strict=True))
    width = sum(abs(float(np.dot(side, ax))) * h for ax, h in zip(axes, zone.product_half,
                                                                     strict=True))
    size = (0.06, 0.06, zone.product_top + OCCLUDER_RISE)
    lateral = side_sign * offset * width
    xy = np.asarray(zone.product_xy) + towards * (reach + OCCLUDER_GAP + size[1] / 2) \
        + side * lateral
    yaw = math.atan2(towards[1], towards[0]) - math.pi / 2  # square on to the camera
    return ClutterItem("occluder_bottle", size, (float(xy[0]), float(xy[1]), size[2] / 2), yaw,
                       rgb, role="occluder")


def plan_clutter(zone: ClutterZone, rng: np.random.Generator, count: int, *,
                 target_colour: bool, occluder: bool, tint: float) -> list[ClutterItem]:
    """Up to `count` distractors in places the zone allows (fewer if the table is full)."""
    spare = [n for n in COLOR_RGB if n not in zone.product_colours] or list(COLOR_RGB)
    # The occluder and the target-coloured one count among `count` (made even if it is 0).
    roles = ["occluder"] * occluder
    roles += ["target_colour"] * (target_colour and bool(zone.target_colours))
    roles += ["distractor"] * max(0, count - len(roles))
    items: list[ClutterItem] = []
    for k, role in enumerate(roles):
        draw = np.random.default_rng(rng.integers(2**63))  # one sub-stream per item
        colour = (str(draw.choice(zone.target_colours)) if role == "target_colour"
                  else str(draw.choice(spare)))
        rgb = tint_within(colour, draw, tint)
        if role == "occluder":
            side = float(draw.choice([-1.0, 1.0]))
            for flip in (side, -side):  # the other front corner if the first is not free
                item = _occluder(zone, flip, float(draw.uniform(0.45, 0.75)), rgb)
                if (not any(math.dist(item.position[:2], c) < r + 0.05 for c, r in zone.keep_out)
                        and all(zone.visible(x) for x in _corners(np.asarray(item.position[:2]),
                                                                  item.size, item.yaw))):
                    items.append(item)
                    break
            continue
        kind = ("carton" if role == "target_colour"
                else str(draw.choice([n for n in CLUTTER_KINDS if n != "carton"])))
        size = CLUTTER_KINDS[kind]
        radius = math.hypot(size[0], size[1]) / 2
        for _ in range(300):
            xy = np.asarray(zone.product_xy) + draw.uniform([-0.65, -0.45], [0.65, 0.45])
            yaw = float(draw.uniform(-math.pi, math.pi))
            gap = footprint_distance(xy, zone.product_xy, zone.product_half, zone.product_yaw)
            if gap < FOOTPRINT_MARGIN + radius:
                continue
            if any(math.dist(xy, c) < r + radius for c, r in zone.keep_out):
                continue
            if any(_segment_distance(xy, a, b) < hw + radius for a, b, hw in zone.corridors):
                continue
            if any(math.dist(xy, it.position[:2]) < radius + math.hypot(*it.size[:2]) / 2 + 0.03
                   for it in items):
                continue
            if not all(zone.visible(corner) for corner in _corners(xy, size, yaw)):
                continue
            items.append(ClutterItem(f"{kind}_{k}", size, (float(xy[0]), float(xy[1]),
                                                           size[2] / 2), yaw, rgb, role))
            break
    return items


# --- the realised cell ----------------------------------------------------------------------

@dataclass(frozen=True)
class TableLook:
    """The table's colour and, if textured, its texture image (RGB, uint8)."""

    rgb: tuple[int, int, int]
    texture: np.ndarray | None = None


class Realism:
    """A level, a seed and the resolved knobs; every draw the cell makes from them."""

    def __init__(self, level: str = "none", seed: int = 0,
                 overrides: Mapping[str, Any] | None = None):
        self.level, self.seed = level, seed
        index = LEVELS.index(level)
        self.knobs: dict[str, Any] = {n: k.levels[index] for n, k in KNOBS.items()}
        self.knobs.update(overrides or {})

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

    def active(self, group: str) -> bool:
        """Whether any knob of a group is on (non-zero or True)."""
        return any(self.knobs[n] for n, k in KNOBS.items() if k.group == group)

    def rng(self, *stream: object) -> np.random.Generator:
        """The seeded generator of one named stream."""
        return np.random.default_rng(_stream(self.seed, *stream))

    # light ------------------------------------------------------------------------------

    def light(self) -> dict[str, Any] | None:
        """getCameraImage's light arguments, or None for the renderer's own defaults (which
        must then never be passed: TinyRenderer keeps the last light a client was given)."""
        if not self.active("light"):
            return None
        k, d = self.knobs, self.rng("light").uniform(-1.0, 1.0, size=6)
        azimuth = math.radians(math.degrees(math.atan2(30, -50)) + d[0] * k["light_direction_deg"])
        elevation = math.radians(float(np.clip(
            math.degrees(math.atan2(100, math.hypot(50, 30))) + d[1] * k["light_direction_deg"] / 2,
            LIGHT_ELEVATION[0], LIGHT_ELEVATION[1])))
        gain = 1.0 + d[2] * k["light_intensity"]
        moved = (d[3] + 1) / 2 * k["light_contrast"]
        return {"lightDirection": [math.cos(elevation) * math.cos(azimuth),
                                   math.cos(elevation) * math.sin(azimuth), math.sin(elevation)],
                "lightColor": list(kelvin_rgb(6500.0 + d[4] * k["light_kelvin"])),
                "lightDistance": 2.0, "shadow": int(bool(k["shadows"])),
                "lightAmbientCoeff": max(0.0, 0.6 - moved) * gain,
                "lightDiffuseCoeff": (0.35 + moved) * gain,
                "lightSpecularCoeff": 0.05 + (d[5] + 1) / 2 * k["light_specular"]}

    # camera -----------------------------------------------------------------------------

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
        rng = self.rng("table")
        d = rng.uniform(-1.0, 1.0, size=3)
        hsv = TABLE_HSV + np.rint(d * np.multiply(TABLE_SPAN, self.knobs["table_tint"]))
        hsv = np.clip(hsv, [0, 36, 160], [179, 79, 245]).astype(int)
        if names_of_hsv(hsv):  # never a part's colour (the band is chosen so; kept as a check)
            hsv = TABLE_HSV
        amplitude = float(self.knobs["table_texture"])
        if amplitude <= 0:
            return TableLook(_rgb(hsv))
        return TableLook(_rgb(hsv), _texture(rng, hsv, amplitude, size))

    def clutter(self, zone: ClutterZone) -> list[ClutterItem]:
        """The distractors of this cell, placed in the zone."""
        count = int(self.knobs["clutter"])
        k = self.knobs
        if count <= 0 and not (k["clutter_occluder"] or k["clutter_target_colour"]):
            return []
        return plan_clutter(zone, self.rng("clutter"), count,
                            target_colour=bool(k["clutter_target_colour"]),
                            occluder=bool(k["clutter_occluder"]), tint=float(k["part_tint"]))


def _smooth_noise(rng: np.random.Generator, size: int, sigma: float) -> np.ndarray:
    """Gaussian-blurred white noise scaled to unit standard deviation."""
    small = max(8, int(size / max(sigma / 4, 1)))  # blur at a coarse scale, then upsample
    noise = rng.standard_normal((small, small)).astype(np.float32)
    noise = cv2.GaussianBlur(noise, (0, 0), sigma * small / size)
    noise = cv2.resize(noise, (size, size), interpolation=cv2.INTER_CUBIC)
    return noise / max(float(noise.std()), 1e-6)


def _texture(rng: np.random.Generator, hsv: np.ndarray, amplitude: float,
             size: int) -> np.ndarray:
    """A wood-grain or speckled-laminate texture around a table colour (RGB, uint8); texels a
    colour name would claim are put back to the plain colour."""
    yy = np.arange(size, dtype=np.float32)[:, None]
    if rng.uniform() < 0.5:  # wood: stripes along the table's x, bent by slow noise
        warp = _smooth_noise(rng, size, size / 6) * size / 40
        period = rng.uniform(size / 90, size / 45)
        pattern = np.sin(2 * math.pi * (yy + warp) / period) * 0.7 \
            + _smooth_noise(rng, size, 2.0) * 0.3
    else:  # laminate: fine speckle over a slow cloud
        pattern = _smooth_noise(rng, size, 1.5) * 0.6 + _smooth_noise(rng, size, size / 10) * 0.4
    img = np.empty((size, size, 3), np.float32)
    img[..., 0] = hsv[0]
    img[..., 1] = hsv[1] + pattern * amplitude / 3
    img[..., 2] = hsv[2] + pattern * amplitude
    img = np.clip(np.rint(img), 0, [179, 255, 255]).astype(np.uint8)
    img[in_any_range(img)] = hsv.astype(np.uint8)
    return cv2.cvtColor(img, cv2.COLOR_HSV2RGB)


BANK_PAD = 64  # noise banks are this many pixels larger than the frame, each way


class Sensor:
    """One camera's light, colour and depth model; per-job draws fixed at construction, the
    noise of frame n drawn from the seed, the view and n.

    Per-pixel Gaussian noise costs more than the rest of the model together (a million draws
    a frame), so each camera draws one bank of it per job, BANK_PAD pixels larger than its
    frames, and frame n reads it at an offset drawn for n: 4096 distinct noise fields, each
    white, none read at the same place twice in a row.
    """

    def __init__(self, realism: Realism, view: str):
        self.realism, self.view = realism, view
        self.light = realism.light()
        k = self.knobs = realism.knobs
        d = realism.rng("sensor", view).uniform(-1.0, 1.0, size=4)
        self.gain = 2.0 ** (d[0] * k["exposure_stops"])
        self.white = np.array([1.0 + d[1] * k["white_balance"], 1.0,
                               1.0 + d[2] * k["white_balance"]], np.float32)
        self.blur = k["blur_px"] * (0.75 + d[3] / 4)  # half..all of the knob
        self._cache: dict[tuple, np.ndarray] = {}

    def vignette(self, h: int, w: int) -> np.ndarray:
        """Per-pixel gain: 1 at the centre, 1 - vignetting at the corners (radius squared)."""
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / (((w - 1) / 2) ** 2
                                                                       + ((h - 1) / 2) ** 2)
        return 1.0 - self.knobs["vignetting"] * r2

    def _gains(self, h: int, w: int) -> np.ndarray:
        """Vignetting x exposure x white balance per pixel and channel, made once per size.
        (White balance before the noise rather than after: the noise then misses a gain
        error of a few percent, which no test of a frame could tell.)"""
        key = ("gains", h, w)
        if key not in self._cache:
            gains = np.ones((h, w, 3), np.float32) * (self.white * np.float32(self.gain))
            if self.knobs["vignetting"]:
                gains *= self.vignette(h, w)[..., None]
            self._cache[key] = gains
        return self._cache[key]

    def _noise(self, shape: tuple[int, ...], name: str, rng: np.random.Generator) -> np.ndarray:
        """Standard normal noise of `shape` for one frame, read from this camera's bank."""
        key = ("bank", name, shape)
        if key not in self._cache:
            big = (shape[0] + BANK_PAD, shape[1] + BANK_PAD, *shape[2:])
            self._cache[key] = self.realism.rng("bank", self.view, name).standard_normal(
                big, dtype=np.float32)
        dy, dx = rng.integers(0, BANK_PAD, size=2)
        return self._cache[key][dy:dy + shape[0], dx:dx + shape[1]]

    def apply(self, rgb: np.ndarray, depth: np.ndarray, index: int) -> tuple[np.ndarray,
                                                                             np.ndarray]:
        """Frame `index` of this camera as the sensor delivers it."""
        rng = self.realism.rng("frame", self.view, index)
        return self.colour(rgb, rng), self.depth(depth, rng)

    def colour(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Optics (blur, vignetting), exposure, white balance, shot and read noise, JPEG."""
        k = self.knobs
        if not self.realism.active("colour"):
            return rgb
        if self.blur > 0:
            rgb = cv2.GaussianBlur(rgb, (0, 0), self.blur)
        img = cv2.multiply(rgb.astype(np.float32), self._gains(*rgb.shape[:2]))
        if k["read_noise"] or k["shot_noise"]:
            sigma = np.sqrt(k["read_noise"] ** 2 + k["shot_noise"] ** 2 * np.maximum(img, 0.0))
            img += self._noise(img.shape, "colour", rng) * sigma
        out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
        if k["jpeg_loss"]:
            quality = int(round(100 - k["jpeg_loss"]))
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR),
                                   [cv2.IMWRITE_JPEG_QUALITY, quality])
            assert ok, "JPEG encoding of a camera frame failed"
            out = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        return out

    def depth(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noise and quantisation growing with z**2, missing returns at depth jumps and at
        random (NaN; inf stays 'nothing within range')."""
        k = self.knobs
        if not self.realism.active("depth"):
            return depth
        z = depth.astype(np.float32)
        finite = np.isfinite(z)
        z2 = np.where(finite, z, 0.0) ** 2
        if k["depth_noise_m"]:
            z = z + self._noise(z.shape, "depth", rng) * (k["depth_noise_m"] * z2)
        if k["depth_step_m"]:  # in disparity (1/z), as stereo and structured light do
            q = k["depth_step_m"]
            with np.errstate(divide="ignore"):
                levels = np.maximum(np.rint(1.0 / (z * q)), 1.0)
            z = np.where(finite, 1.0 / (levels * q), z).astype(np.float32)
        missing = np.zeros(z.shape, bool)
        if k["depth_edge_px"] and k["depth_edge_drop"]:
            missing |= depth_edges(depth, int(k["depth_edge_px"])) \
                & (rng.random(z.shape, dtype=np.float32) < k["depth_edge_drop"])
        if k["depth_dropout"]:
            missing |= rng.random(z.shape, dtype=np.float32) < k["depth_dropout"]
        z[missing] = np.nan
        return z


EDGE_JUMP_M = 0.01  # neighbouring depths further apart than this are a depth edge


def depth_edges(depth: np.ndarray, width: int) -> np.ndarray:
    """Pixels within `width` px of a depth jump (an object's outline against what is behind)."""
    far = np.where(np.isfinite(depth), depth, 10.0).astype(np.float32)
    kernel = np.ones((3, 3), np.uint8)
    jump = (cv2.dilate(far, kernel) - cv2.erode(far, kernel)) > EDGE_JUMP_M
    if width > 1:
        jump = cv2.dilate(jump.astype(np.uint8), np.ones((2 * width - 1, 2 * width - 1),
                                                          np.uint8)) > 0
    return jump
