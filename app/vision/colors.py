"""Colour names shared by the renderer, the drawing decoder and perception.

`COLOR_RGB` is how the simulator paints a named colour. `HSV_RANGES` is how vision finds a named
colour in an image (OpenCV HSV: H 0-179, S and V 0-255); ranges are deliberately wide so that
shading, lighting and other renderers still match. `name_of_rgb` names an arbitrary colour.
"""

from __future__ import annotations

import colorsys

import cv2
import numpy as np

COLOR_RGB: dict[str, tuple[int, int, int]] = {
    "red": (200, 40, 40),
    "orange": (235, 130, 30),
    "yellow": (230, 210, 40),
    "green": (40, 170, 60),
    "cyan": (40, 190, 200),
    "blue": (40, 80, 200),
    "purple": (130, 60, 180),
    "pink": (230, 120, 170),
    "brown": (120, 75, 40),
    "black": (25, 25, 25),
    "gray": (110, 110, 115),
    "silver": (180, 180, 185),
    "white": (240, 240, 240),
}

# (h_lo, h_hi, s_lo, s_hi, v_lo, v_hi); red wraps around 0 so it has two ranges.
HSV_RANGES: dict[str, list[tuple[int, int, int, int, int, int]]] = {
    "red": [(0, 7, 90, 255, 50, 255), (170, 179, 90, 255, 50, 255)],
    "orange": [(8, 19, 90, 255, 80, 255)],
    "yellow": [(20, 34, 90, 255, 80, 255)],
    "green": [(35, 85, 70, 255, 40, 255)],
    "cyan": [(86, 99, 70, 255, 50, 255)],
    "blue": [(100, 128, 70, 255, 40, 255)],
    "purple": [(129, 155, 60, 255, 40, 255)],
    "pink": [(156, 169, 50, 255, 80, 255)],
    "brown": [(5, 20, 80, 255, 30, 140)],
    "black": [(0, 179, 0, 255, 0, 50)],
    "gray": [(0, 179, 0, 45, 60, 150)],
    "silver": [(0, 179, 0, 35, 151, 215)],
    "white": [(0, 179, 0, 30, 216, 255)],
}

# Greys by value alone, for surfaces known to stand on the product (app.vision.scene): light,
# exposure and a lifted black move a grey part's value by a third and tint it, which the narrow
# ranges above do not survive. These overlap; what keeps them apart is that a product seldom
# has two neighbouring greys, and the table, which they would all match, does not stand.
ACHROMATIC_S = 60
ACHROMATIC_V: dict[str, tuple[int, int]] = {
    "black": (0, 90), "gray": (40, 190), "silver": (120, 255), "white": (165, 255)}

SYNONYMS = {"grey": "gray", "dark gray": "gray", "dark grey": "gray", "violet": "purple",
            "magenta": "pink", "teal": "cyan", "light gray": "silver", "light grey": "silver"}


def canonical(name: str) -> str:
    """The canonical name for a colour word ('grey' -> 'gray'); unknown names pass through."""
    key = name.strip().lower()
    return SYNONYMS.get(key, key)


def name_of_rgb(rgb: tuple[int, int, int]) -> str:
    """Name a colour by hue, saturation and value (the inverse of `COLOR_RGB`, approximately)."""
    r, g, b = (c / 255.0 for c in rgb)
    h, s, v = colorsys.rgb_to_hsv(r, g, b)
    if v < 0.2:
        return "black"
    if s < 0.18:
        if v > 0.85:
            return "white"
        return "silver" if v > 0.6 else "gray"
    deg = h * 360
    if deg < 15 or deg >= 340:
        return "brown" if v < 0.55 and deg < 15 else "red"
    if deg < 40:
        return "brown" if v < 0.55 else "orange"
    if deg < 70:
        return "yellow"
    if deg < 170:
        return "green"
    if deg < 200:
        return "cyan"
    if deg < 258:
        return "blue"
    if deg < 310:
        return "purple"
    return "pink"


def _lab(rgb: np.ndarray) -> np.ndarray:
    """CIE Lab (OpenCV's 8-bit scaling) of (N, 3) RGB colours."""
    px = np.clip(np.asarray(rgb, np.float64), 0, 255).astype(np.uint8).reshape(-1, 1, 3)
    return cv2.cvtColor(px, cv2.COLOR_RGB2LAB).reshape(-1, 3).astype(np.float64)


_PALETTE = list(COLOR_RGB)
_PALETTE_LAB = _lab(np.array([COLOR_RGB[n] for n in _PALETTE]))


def nearest_name(rgb: tuple[float, float, float]) -> str:
    """The colour name whose painted colour lies nearest in Lab: a forgiving judge of one
    region's (median) colour where the HSV ranges, built for pixels, are too strict."""
    d = np.linalg.norm(_PALETTE_LAB - _lab(np.array([rgb]))[0], axis=1)
    return _PALETTE[int(np.argmin(d))]
