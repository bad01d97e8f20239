"""Step verification (beyond the paper): after an action, did the part leave its place and
arrive at the deposit? Judged from images only: depth at the grip point in the work view, and
new surface of the part's colour in the deposit view.

A real sensor's noise must not decide either: depths are medians over windows, pixels without
depth are no evidence either way, a deposit pixel counts as raised only by more than the
frame pair's own depth noise, and the new surface must be one connected region. The deposit
camera sees no marker, so its colours are balanced against the table as the work camera saw it
(the table is most of what it sees).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from app.pipeline.cell import Frame
from app.vision.colors import ACHROMATIC_S, ACHROMATIC_V, canonical, nearest_name
from app.vision.constancy import CLIPPED
from app.vision.depth import smoothed
from app.vision.scene import SceneView

LEFT_DROP_M = 0.008  # the surface under the grip point must fall by this much
RAISED_M = 0.005  # a deposit pixel counts as new when it came this much nearer the camera
RAISED_NOISE = 4.0  # ... and by this many sigmas of the depth difference's noise
MIN_NEW_PIXELS = 40  # of the part's colour, in one region of the deposit view
GAIN_RANGE = (0.5, 2.0)  # the deposit view's balance is trusted within this
# A region's median grey may keep more of the light's tint than pixels on the product may: in
# the tray only what came nearer the camera is judged, never the table.
LOOSER_S = 20


@dataclass
class Verdict:
    """What verification saw, with the numbers behind it."""

    left_place: bool
    surface_drop_m: float
    arrived: bool | None  # None when the cell has no deposit view
    new_pixels: int

    @property
    def ok(self) -> bool:
        return self.left_place and self.arrived is not False

    def as_dict(self) -> dict:
        return {**asdict(self), "ok": self.ok}


def _valid(depth: np.ndarray) -> np.ndarray:
    """Pixels with a depth (a sensor marks the others 0, NaN or inf)."""
    return np.isfinite(depth) & (depth > 0)


def _depth_at(frame: Frame, u: float, v: float, radius: int = 3) -> float:
    """Median valid depth in a small window around (u, v)."""
    h, w = frame.depth.shape
    iu, iv = int(round(u)), int(round(v))
    win = frame.depth[max(0, iv - radius):min(h, iv + radius + 1),
                      max(0, iu - radius):min(w, iu + radius + 1)]
    valid = win[_valid(win)]
    return float(np.median(valid)) if valid.size else float("inf")


def _smooth_depth(frame: Frame) -> tuple[np.ndarray, np.ndarray]:
    """The depth with holes filled and a 5x5 median taken, and where it had no value."""
    return smoothed(np.where(_valid(frame.depth), frame.depth, np.nan).astype(np.float32))


def balanced(rgb: np.ndarray, reference: np.ndarray, table_rgb: tuple[float, ...] | None
             ) -> np.ndarray:
    """`rgb` with per-channel gains that make `reference`'s median read as `table_rgb`.

    Where either view's table reads clipped the gains cannot be known (an overexposed table
    says only that it is at least that bright): the frame is left as it is."""
    if table_rgb is None:
        return rgb
    seen = np.median(reference[..., :3].reshape(-1, 3), axis=0).astype(np.float64)
    want = np.asarray(table_rgb, np.float64)
    if (seen >= CLIPPED).any() or (want >= CLIPPED).any():
        return rgb
    gains = np.clip(want / np.maximum(seen, 1.0), *GAIN_RANGE)
    if np.all(np.abs(gains - 1.0) < 0.01):
        return rgb
    out = np.clip(np.round(rgb[..., :3] * gains), 0, 255).astype(np.uint8)
    out[rgb[..., :3] >= CLIPPED] = 255
    return out


def new_surface(color: str | None, before: Frame, after: Frame,
                table_rgb: tuple[float, ...] | None = None) -> int:
    """Pixels of the largest region that came nearer the camera and has the colour.

    A region has the colour when most of its pixels are in the colour's range or its median
    colour is nearer that colour than any other (light, white balance and exposure move a
    grey part's pixels out of the narrow grey ranges, but not nearer another colour).
    """
    zb, missing_b = _smooth_depth(before)
    za, missing_a = _smooth_depth(after)
    known = ~missing_b & ~missing_a
    diff = zb - za
    noise = 1.4826 * float(np.median(np.abs(diff[known] - np.median(diff[known])))) \
        if known.any() else 0.0
    raised = known & (diff > max(RAISED_M, RAISED_NOISE * noise))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(raised.astype(np.uint8),
                                                           connectivity=8)
    regions = [k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= MIN_NEW_PIXELS]
    if not color:
        return max((int(stats[k, cv2.CC_STAT_AREA]) for k in regions), default=0)
    rgb = balanced(after.rgb, before.rgb, table_rgb)
    mask = SceneView.build(rgb).colour(color)[0]
    best = 0
    for k in regions:
        region = labels == k
        share = float(mask[region].mean())
        if share >= 0.5:
            best = max(best, int(mask[region].sum()))
        elif looks(color, np.median(rgb[region], axis=0)):
            best = max(best, int(stats[k, cv2.CC_STAT_AREA]))
    return best


def looks(color: str, rgb: np.ndarray) -> bool:
    """Whether one region's colour reads as the named colour: nearest in Lab for a hue, by
    value within the wide grey ranges for a grey."""
    want = canonical(color)
    if want in ACHROMATIC_V:
        hsv = cv2.cvtColor(np.clip(rgb, 0, 255).astype(np.uint8).reshape(1, 1, 3),
                           cv2.COLOR_RGB2HSV)[0, 0]
        lo, hi = ACHROMATIC_V[want]
        return bool(hsv[1] <= ACHROMATIC_S + LOOSER_S and lo <= hsv[2] <= hi)
    return nearest_name(tuple(float(c) for c in rgb)) == want


def verify(point_2d: tuple[float, float], color: str | None, before: Frame, after: Frame,
           deposit_before: Frame | None, deposit_after: Frame | None, *,
           table_rgb: tuple[float, ...] | None = None) -> Verdict:
    """Compare the views before and after the action; `table_rgb` is the bare table's colour
    in the (corrected) work view, which balances the deposit view's colours."""
    u, v = point_2d
    # Farther from the camera after = the surface under the grip point went down.
    drop = _depth_at(after, u, v) - _depth_at(before, u, v)
    left = bool(drop > LEFT_DROP_M or not np.isfinite(drop))
    arrived, new_pixels = None, 0
    if deposit_before is not None and deposit_after is not None:
        new_pixels = new_surface(color, deposit_before, deposit_after, table_rgb)
        arrived = new_pixels >= MIN_NEW_PIXELS
    return Verdict(left_place=left, surface_drop_m=round(float(drop), 4) if np.isfinite(drop)
                   else -1.0, arrived=arrived, new_pixels=new_pixels)
