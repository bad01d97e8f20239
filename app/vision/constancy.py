"""Colour constancy from references the cell really has, and the sensor noise of a frame.

The ArUco marker is printed black on white: its black border and the white margin around it
are a black level and a white point seen under this frame's light, exposure and white balance.
`marker_balance` reads them and maps every channel so that they read as they do in the
nominal cell, which brings the part colours back to where the colour names expect them.
`flat_field` then removes a slow brightness change across the frame (vignetting, uneven light)
measured on the bare table.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

# The marker's white margin and black border as the nominal cell renders them (grey levels).
REF_WHITE = 239.0
REF_BLACK = 0.0
CLIPPED = 250  # a channel this bright may be clipped: its true level is unknown
# Rings of the marker, as fractions of the black square's half-diagonal from its centre. The
# black border bit spans 4/6-6/6 of the square and the white margin 1.0-1.4; the rings keep
# clear of the edges between them, which blur and JPEG smear.
BLACK_RING = (0.74, 0.93)
WHITE_RING = (1.10, 1.30)
IDENTITY_TOL = 1.5  # grey levels: references this close to nominal leave the frame as it is


@dataclass(frozen=True)
class Balance:
    """Per-channel black level and white point of a frame, and the affine map to nominal."""

    black: tuple[float, float, float]
    white: tuple[float, float, float]

    @property
    def gain(self) -> np.ndarray:
        span = np.maximum(np.subtract(self.white, self.black), 1.0)
        return (REF_WHITE - REF_BLACK) / span

    @property
    def identity(self) -> bool:
        """Whether the frame already reads nominal (the map would change nothing)."""
        return bool(np.all(np.abs(np.subtract(self.white, REF_WHITE)) <= IDENTITY_TOL)
                    and np.all(np.abs(np.subtract(self.black, REF_BLACK)) <= IDENTITY_TOL))

    def apply(self, rgb: np.ndarray) -> np.ndarray:
        """The frame with this balance undone; the same array when nothing would change."""
        if self.identity:
            return rgb
        lut = np.empty((256, 1, 3), np.uint8)
        levels = np.arange(256, dtype=np.float64)
        for c in range(3):
            mapped = (levels - self.black[c]) * self.gain[c] + REF_BLACK
            lut[:, 0, c] = np.clip(np.round(mapped), 0, 255).astype(np.uint8)
            lut[int(CLIPPED):, 0, c] = 255  # a clipped value stays clipped: its level is unknown
        return cv2.LUT(np.ascontiguousarray(rgb[..., :3]), lut)

    def as_dict(self) -> dict:
        return {"black": [round(float(b), 1) for b in self.black],
                "white": [round(float(w), 1) for w in self.white]}


def _ring(shape: tuple[int, int], corners: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Pixels between two scaled copies of the marker's quadrilateral."""
    centre = corners.mean(axis=0)
    outer = np.zeros(shape, np.uint8)
    inner = np.zeros(shape, np.uint8)
    cv2.fillConvexPoly(outer, np.round(centre + hi * (corners - centre)).astype(np.int32), 1)
    cv2.fillConvexPoly(inner, np.round(centre + lo * (corners - centre)).astype(np.int32), 1)
    return (outer > 0) & (inner == 0)


def marker_balance(rgb: np.ndarray, corners: np.ndarray) -> Balance | None:
    """The frame's black level and white point from the marker; None if too little of it shows.

    Medians, so sensor noise, a speck of dirt or a specular glint do not move them. A white
    channel that reads clipped says only that the exposure is at least that high; its gain is
    then taken from the unclipped channels (the light's colour cannot be told there).
    """
    h, w = rgb.shape[:2]
    corners = np.asarray(corners, np.float64).reshape(4, 2)
    centre = corners.mean(axis=0)
    reach = np.abs(1.5 * (corners - centre)).max(axis=0)
    lo = np.floor(centre - reach).astype(int)
    hi = np.ceil(centre + reach).astype(int)
    u0, v0 = max(lo[0], 0), max(lo[1], 0)
    u1, v1 = min(hi[0] + 1, w), min(hi[1] + 1, h)
    if u1 - u0 < 8 or v1 - v0 < 8:
        return None
    crop = rgb[v0:v1, u0:u1, :3]
    local = corners - (u0, v0)
    dark = crop[_ring(crop.shape[:2], local, *BLACK_RING)]
    light = crop[_ring(crop.shape[:2], local, *WHITE_RING)]
    if len(dark) < 20 or len(light) < 20:
        return None
    black = np.median(dark, axis=0).astype(np.float64)
    white = np.median(light, axis=0).astype(np.float64)
    if np.any(white - black < 20):
        return None  # no contrast: the marker is in deep shadow or not where we think
    clipped = white >= CLIPPED
    if clipped.all():
        # Overexposed: the marker says only that the frame is at least this bright, so no gain
        # is taken from it (dimming would hide what clipped); the black level still holds.
        white = black + (REF_WHITE - REF_BLACK)
    elif clipped.any():
        # Keep the colour of the unclipped channels; a clipped one gets their mean gain.
        gain = (REF_WHITE - REF_BLACK) / (white[~clipped] - black[~clipped])
        white[clipped] = black[clipped] + (REF_WHITE - REF_BLACK) / float(gain.mean())
    return Balance(black=tuple(black), white=tuple(white))  # type: ignore[arg-type]


FLAT_TOL = 0.03  # a field within 3 % of flat everywhere is left alone


def flat_field(rgb: np.ndarray, table: np.ndarray, anchor: tuple[float, float] | None = None,
               *, step: int = 4) -> np.ndarray:
    """The frame with a smooth brightness field removed, measured on the bare table.

    A quadratic in the image coordinates fits the log brightness of table pixels (every
    `step`-th, twice trimmed of outliers: texture, shadows, dirt), which holds vignetting and a
    light gradient; the frame is divided by it, normalised to 1 at `anchor` (where the
    marker's white point was read) or at the table's median. No table, or a flat field: the
    same array.
    """
    h, w = table.shape
    vs, us = np.nonzero(table[::step, ::step])
    if len(vs) < 200:
        return rgb
    vs, us = vs * step, us * step
    lum = rgb[vs, us, :3].astype(np.float64).mean(axis=1)
    ok = lum > 8
    vs, us, y = vs[ok], us[ok], np.log(lum[ok])
    if len(y) < 200:
        return rgb

    def design(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        x, z = (u - w / 2) / (w / 2), (v - h / 2) / (h / 2)
        return np.column_stack([np.ones_like(x), x, z, x * x, x * z, z * z])

    a = design(us.astype(np.float64), vs.astype(np.float64))
    keep = np.ones(len(y), bool)
    for _ in range(3):
        coef, *_ = np.linalg.lstsq(a[keep], y[keep], rcond=None)
        res = y - a @ coef
        mad = 1.4826 * float(np.median(np.abs(res[keep] - np.median(res[keep]))))
        keep = np.abs(res - np.median(res[keep])) <= max(2.5 * mad, 0.02)
    # Evaluated by broadcasting a row of x against a column of z: no (H*W, 6) design matrix.
    x = ((np.arange(w, dtype=np.float32) - w / 2) / (w / 2))[None, :]
    z = ((np.arange(h, dtype=np.float32) - h / 2) / (h / 2))[:, None]
    c = coef.astype(np.float32)
    field = c[0] + c[1] * x + c[2] * z + c[3] * x * x + c[4] * x * z + c[5] * z * z
    if anchor is not None:
        au = min(max(anchor[0], 0.0), w - 1.0)
        av = min(max(anchor[1], 0.0), h - 1.0)
        ref = float((design(np.array([au]), np.array([av])) @ coef)[0])
    else:
        ref = float(np.median(a[keep] @ coef))
    # Only where it matters: the field over the table's own extent, not its extrapolation.
    if float(np.abs(a @ coef - ref).max()) <= FLAT_TOL:
        return rgb
    gain = np.exp(np.float32(ref) - field)
    out = cv2.multiply(np.ascontiguousarray(rgb[..., :3]), cv2.merge([gain, gain, gain]),
                       dtype=cv2.CV_8U)
    out[rgb[..., :3] >= CLIPPED] = 255  # a clipped value stays clipped: its level is unknown
    return out
