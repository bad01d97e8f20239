"""Step verification (beyond the paper): after an action, did the part leave its place and
arrive at the deposit? Judged from images only: depth at the grip point in the work view, and
new surface of the part's colour in the deposit view."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from app.pipeline.cell import Frame
from app.vision.segment import color_mask

LEFT_DROP_M = 0.008  # the surface under the grip point must fall by this much
RAISED_M = 0.005  # a deposit pixel counts as new when it came this much nearer the camera
MIN_NEW_PIXELS = 40  # of the part's colour, in the deposit view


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


def _depth_at(frame: Frame, u: float, v: float, radius: int = 3) -> float:
    """Median valid depth in a small window around (u, v)."""
    h, w = frame.depth.shape
    iu, iv = int(round(u)), int(round(v))
    win = frame.depth[max(0, iv - radius):min(h, iv + radius + 1),
                      max(0, iu - radius):min(w, iu + radius + 1)]
    valid = win[np.isfinite(win)]
    return float(np.median(valid)) if valid.size else float("inf")


def verify(point_2d: tuple[float, float], color: str | None, before: Frame, after: Frame,
           deposit_before: Frame | None, deposit_after: Frame | None) -> Verdict:
    """Compare the views before and after the action."""
    u, v = point_2d
    # Farther from the camera after = the surface under the grip point went down.
    drop = _depth_at(after, u, v) - _depth_at(before, u, v)
    left = bool(drop > LEFT_DROP_M or not np.isfinite(drop))
    arrived, new_pixels = None, 0
    if deposit_before is not None and deposit_after is not None:
        far = 1e3  # where nothing was seen (inf), as a distance that compares cleanly
        raised = (np.nan_to_num(deposit_before.depth, posinf=far)
                  - np.nan_to_num(deposit_after.depth, posinf=far)) > RAISED_M
        if color:
            raised &= color_mask(deposit_after.rgb, color)
        new_pixels = int(raised.sum())
        arrived = new_pixels >= MIN_NEW_PIXELS
    return Verdict(left_place=left, surface_drop_m=round(float(drop), 4) if np.isfinite(drop)
                   else -1.0, arrived=arrived, new_pixels=new_pixels)
