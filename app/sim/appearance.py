"""The looks a randomised cell paints: part colours tinted inside their colour name, and the
table's tint and generated texture, kept out of every colour name's range (OpenCV HSV, the
convention of app.vision.colors)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from app.vision.colors import COLOR_RGB, HSV_RANGES


def hsv_of(rgb: tuple[int, int, int]) -> np.ndarray:
    """OpenCV HSV of one RGB colour (the convention of app.vision.colors)."""
    return cv2.cvtColor(np.uint8([[rgb]]), cv2.COLOR_RGB2HSV)[0, 0].astype(int)


def rgb_of(hsv: np.ndarray) -> tuple[int, int, int]:
    """The 8-bit RGB colour of an OpenCV HSV triple (clipped to the HSV ranges)."""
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
    base, names = hsv_of(nominal), names_of_hsv(hsv_of(nominal))
    for d in draws:
        hsv = base + np.rint(d * np.multiply(TINT_SPAN, strength)).astype(int)
        hsv[0] %= 180
        if not (0 <= hsv[1] <= 255 and 0 <= hsv[2] <= 255):
            continue
        rgb = rgb_of(hsv)
        got = hsv_of(rgb)  # the round trip through 8-bit RGB is what the renderer paints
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


@dataclass(frozen=True)
class TableLook:
    """The table's colour and, if textured, its texture image (RGB, uint8)."""

    rgb: tuple[int, int, int]
    texture: np.ndarray | None = None


def draw_table_look(rng: np.random.Generator, tint: float, texture: float,
                    size: int) -> TableLook:
    """The table tinted by up to `tint` x TABLE_SPAN and, when `texture` (grey levels) is
    positive, textured with that contrast in a size x size image."""
    d = rng.uniform(-1.0, 1.0, size=3)
    hsv = TABLE_HSV + np.rint(d * np.multiply(TABLE_SPAN, tint))
    hsv = np.clip(hsv, [0, 36, 160], [179, 79, 245]).astype(int)
    if names_of_hsv(hsv):  # never a part's colour (the band is chosen so; kept as a check)
        hsv = TABLE_HSV
    if texture <= 0:
        return TableLook(rgb_of(hsv))
    return TableLook(rgb_of(hsv), _texture(rng, hsv, texture, size))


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
