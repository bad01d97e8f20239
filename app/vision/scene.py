"""One frame as perception reads it: colour masks that hold on a real camera's frames.

`SceneView` joins colour and depth. The colour image is smoothed first when the sensor is
noisy (a 5x5 median keeps edges where they are); with a height map, a part's mask keeps only
what stands on the table (the bare table, its shadows, the flat marker and a tint of the
table can never be a part) and the product's footprint tells a part from a thing of the same
colour standing elsewhere on the table. Without heights (a plain photo) it is the colour mask
alone, as before.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from app.vision.colors import ACHROMATIC_S, ACHROMATIC_V, HSV_RANGES, canonical
from app.vision.constancy import CLIPPED
from app.vision.depth import Heights, clean_heights, footprint, standing
from app.vision.segment import (
    Blob,
    blobs,
    clean,
    hsv_image,
    largest_face,
    quad_centre,
    shading_edges,
    target_mask,
)

# Grain: the 90th percentile of the brightness step between neighbouring pixels over the frame
# (on a clean render the flat table and faces make it 0; sensor noise and JPEG blocks raise it).
SMOOTH_ABOVE = 8.0  # grain from which masks are taken on a 5x5 median of the frame
EDGE_STEP = 20  # a brightness step this large between neighbours is a fold between faces
EDGE_GRAIN = 2.0  # ... or this many times the grain left after smoothing, if that is more
TOP_BAND_M = 0.006  # a top face's pixels lie this close to its height (plus the depth noise)
NOISY_DEPTH_M = 0.0015  # raw heights noisier than this: top faces from the median map
MEDIAN_BAND_M = 0.004  # ... within this (and half the raw noise) of the top
FACE_SHARE_GRAINY = 0.75  # on a grainy frame the shaded top face must keep this of the band
LOST_CHUNK = 0.03  # shading may take no compact chunk over this share of the band off a face
PIECE_SHARE = 0.1  # an evenly shaded piece this large (of the top band) may be the top face
FACE_STEP_M = 0.003  # pieces whose heights differ less than this (plus noise) are one face
OCCLUDER_M = 0.01  # a neighbour this much higher than a face hides part of it
OCCLUDER_PX = 20  # ... when there are at least this many such neighbours
_SQUARE3 = np.ones((3, 3), np.uint8)
_SQUARE5 = np.ones((5, 5), np.uint8)
_SQUARE7 = np.ones((7, 7), np.uint8)


@dataclass
class SceneView:
    """Masks and depth structure of one frame; build with `view`, which caches the last one."""

    rgb: np.ndarray  # what masks are taken on (smoothed if the frame was noisy)
    grain: float  # of the frame as given (see SMOOTH_ABOVE)
    edge_step: int  # the brightness step that parts faces on `rgb`
    heights: Heights | None
    stand: np.ndarray | None = None  # standing on the table, below the robot
    product: np.ndarray | None = None  # the product's footprint (grown by a few pixels)
    _masks: dict = field(default_factory=dict, repr=False)

    @classmethod
    def build(cls, rgb: np.ndarray, heights: np.ndarray | None = None) -> SceneView:
        g = grain(rgb)
        img, step = rgb, EDGE_STEP
        if g > SMOOTH_ABOVE:
            img = cv2.medianBlur(np.ascontiguousarray(rgb[..., :3]), 5)
            step = max(EDGE_STEP, int(round(EDGE_GRAIN * grain(img))))
        if heights is None:
            return cls(rgb=img, grain=g, edge_step=step, heights=None)
        hm = clean_heights(heights)
        stand = standing(hm.h)
        prod = footprint(stand)
        if prod is not None:
            prod = cv2.dilate(prod.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
        return cls(rgb=img, grain=g, edge_step=step, heights=hm, stand=stand, product=prod)

    def colour(self, color: str | None) -> tuple[np.ndarray, str]:
        """The colour's mask by colour alone, and a word for it (greys by their wide ranges
        when depth tells standing surfaces from the table)."""
        key = canonical(color) if color else None
        if key not in self._masks:
            if key in ACHROMATIC_V and self.stand is not None:
                hsv = hsv_image(self.rgb)
                lo, hi = ACHROMATIC_V[key]
                m = clean((hsv[..., 1] <= ACHROMATIC_S) & (hsv[..., 2] >= lo)
                          & (hsv[..., 2] <= hi))
                self._masks[key] = (m, key)
            else:
                m, word = target_mask(self.rgb, color)
                if key in HSV_RANGES and self.stand is not None:
                    m = m | clean(self._clipped_match(key))
                self._masks[key] = (m, word)
        return self._masks[key]

    def _clipped_match(self, key: str) -> np.ndarray:
        """Pixels with a clipped channel whose true hue may be the colour's.

        Overexposure clips the strongest channel; its true value is higher, which would move
        the hue towards that channel's primary (a clipped orange reads yellow). So a clipped
        pixel matches every colour whose hue range meets the arc from its hue to that primary.
        """
        r, g, b = cv2.split(np.ascontiguousarray(self.rgb[..., :3]))
        clipped = cv2.max(cv2.max(r, g), b) >= CLIPPED  # numpy's max over axis 2 is slow
        out = np.zeros(clipped.shape, bool)
        if not clipped.any():
            return out
        px = self.rgb[clipped]
        hsv = hsv_image(px.reshape(-1, 1, 3)).reshape(-1, 3).astype(int)
        h, sat, val = hsv[:, 0], hsv[:, 1], hsv[:, 2]
        primary = np.array([0, 60, 120])[px.argmax(axis=1)]
        d = (primary - h + 90) % 180 - 90  # the shorter way round the hue circle
        lo, hi = np.minimum(h, h + d), np.maximum(h, h + d)
        hit = np.zeros(len(h), bool)
        # The true saturation and value are at least what shows: the ranges' lower bounds on
        # saturation and upper bounds on value still apply.
        for h0, h1, s0, _, _, v1 in HSV_RANGES[key]:
            meets = np.zeros(len(h), bool)
            for turn in (-180, 0, 180):
                meets |= (lo <= h1 + turn) & (hi >= h0 + turn)
            hit |= meets & (sat >= s0) & (val <= v1)
        out[clipped] = hit
        return out

    def mask(self, color: str | None) -> tuple[np.ndarray, str]:
        """The target colour's mask (standing pixels only, with heights) and a word for it."""
        m, word = self.colour(color)
        if self.stand is None:
            return m, word
        return m & self._grown_stand(), word

    def _grown_stand(self) -> np.ndarray:
        # A part's outline may sit a pixel off its depth edge: grow the standing mask by a
        # pixel so no side of a part is shaved.
        if "_grown" not in self._masks:
            assert self.stand is not None
            self._masks["_grown"] = cv2.dilate(self.stand.astype(np.uint8), _SQUARE3) > 0
        return self._masks["_grown"]

    def flat(self, color: str | None) -> np.ndarray:
        """Pixels of the colour lying flat on the table (a print, a tint, a shadow)."""
        m, _ = self.colour(color)
        return m & ~self._grown_stand() if self.stand is not None else np.zeros_like(m)

    def part_mask(self, color: str | None) -> np.ndarray:
        """The colour's mask on the product only (all of it when no product was found)."""
        m, _ = self.mask(color)
        return m if self.product is None else m & self.product

    def apart(self, color: str | None) -> np.ndarray:
        """Pixels of the colour standing on the table apart from the product."""
        m, _ = self.mask(color)
        return m & ~self.product if self.product is not None else np.zeros_like(m)

    def elsewhere(self, color: str | None) -> int:
        """How many pixels of the colour stand on the table apart from the product."""
        return int(self.apart(color).sum())

    def candidates(self, color: str | None, min_area: int) -> list[Blob]:
        """Regions of the colour on the product, largest first."""
        return blobs(self.part_mask(color), min_area)

    def height_at(self, u: float, v: float, radius: int = 2) -> float | None:
        """Median cleaned height around a pixel; None without heights or where depth is lost."""
        if self.heights is None:
            return None
        hh, ww = self.heights.h.shape
        iu, iv = int(round(u)), int(round(v))
        win = (slice(max(0, iv - radius), min(hh, iv + radius + 1)),
               slice(max(0, iu - radius), min(ww, iu + radius + 1)))
        good = ~self.heights.missing[win]
        if not good.any():
            return None
        return float(np.median(self.heights.h[win][good]))

    def top_face(self, region: np.ndarray) -> np.ndarray:
        """The region's top face: by height when there is depth, then by even shading.

        A box seen obliquely shows its top and one or two side faces in the same colour; under
        a light from the camera's side they are shaded alike and shading cannot part them, but
        the top face is the region's highest flat surface and the side faces fall away from it.
        Shading may also split one face (a highlight; the renderer lights a box face as two
        triangles): every large evenly shaded piece at the top's height belongs to it. On a
        grainy frame shading says nothing and the height alone decides.
        """
        if self.heights is None or not region.any():
            return largest_face(self.rgb, region, step=self.edge_step)
        hs = self.heights
        top = float(np.percentile(hs.h[region], 90))  # from the median map: robust
        # Which pixels lie at the top's height: on the unfiltered map, whose outline keeps the
        # corners a median rounds off, unless the depth is so noisy that only the median map
        # can tell a thin part's side from its top.
        if hs.noise_m > NOISY_DEPTH_M:
            near = np.abs(hs.h - top) <= MEDIAN_BAND_M + 0.5 * hs.noise_m
        else:
            near = np.abs(hs.raw - top) <= TOP_BAND_M + 3.0 * hs.noise_m
        near = region & (cv2.morphologyEx(near.astype(np.uint8), cv2.MORPH_CLOSE, _SQUARE3) > 0)
        total = int(near.sum())
        if total < 0.3 * int(region.sum()):
            return largest_face(self.rgb, region, step=self.edge_step)
        pieces = (near & ~shading_edges(self.rgb, step=self.edge_step)).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(pieces, connectivity=4)
        big = [k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= PIECE_SHARE * total]
        if not big:
            return near  # textured or noisy: no piece dominates, keep all at the top's height
        level = {k: float(np.median(hs.h[labels == k])) for k in big}
        highest = max(level.values())
        keep = [k for k in big if level[k] >= highest - (FACE_STEP_M + 2.0 * hs.noise_m)]
        face = np.isin(labels, keep)
        # Close the one-pixel seams that shading edges left between the pieces of the face,
        # and fill its holes at the top's height: a side face is never inside the top face.
        face = near & (cv2.morphologyEx(face.astype(np.uint8), cv2.MORPH_CLOSE, _SQUARE5) > 0)
        face = near & fill_small_holes(face, share=1.0)
        # Shading should take only thin strips of side face off the height band; a compact
        # chunk of it gone means a glint, a clipped patch or noise split the top face itself
        # (and on a grainy frame what shading keeps must be most of the band): then the band
        # alone is the face.
        lost = cv2.morphologyEx((near & ~face).astype(np.uint8), cv2.MORPH_OPEN, _SQUARE7)
        enough = FACE_SHARE_GRAINY if self.grain > SMOOTH_ABOVE else 0.3
        if int(face.sum()) < enough * total or int(lost.sum()) > LOST_CHUNK * total:
            return fill_small_holes(near)
        return face

    def occluded(self, face: np.ndarray) -> bool:
        """Whether something in front hides part of a top face.

        Along a ray that falls from the camera, what is nearer is higher: whatever hides part
        of a face from the camera stands, where it borders the face in the image, higher than
        the face's top. Parts above it on the product count as well as things in front.
        """
        if self.heights is None or not face.any():
            return False
        top = float(np.median(self.heights.h[face]))
        ring = (cv2.dilate(face.astype(np.uint8), _SQUARE5, iterations=2) > 0) & ~face
        higher = ring & (self.heights.h > top + OCCLUDER_M)
        return int(higher.sum()) >= OCCLUDER_PX

    def face_centre(self, face: np.ndarray) -> tuple[float, float] | None:
        """The centre of a rectangular top face: where its quadrilateral's diagonals cross, or,
        when something hides part of it, the middle of the smallest rectangle around what
        shows (a hidden corner leaves two whole sides, which fix that rectangle)."""
        centre = quad_centre(face)
        if centre is not None or not self.occluded(face):
            return centre
        contours, _ = cv2.findContours(face.astype(np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_NONE)
        if not contours:
            return None
        (u, v), _, _ = cv2.minAreaRect(np.vstack(contours))
        iu, iv = int(round(u)), int(round(v))
        inside = 0 <= iv < face.shape[0] and 0 <= iu < face.shape[1] and face[iv, iu]
        return (float(u), float(v)) if inside else None


def fill_small_holes(mask: np.ndarray, share: float = 0.05) -> np.ndarray:
    """The mask with its holes below `share` of its area filled (glints, noise, a label); a
    large hole is something else (the lid inside a case's rim) and stays."""
    m = mask.astype(np.uint8)
    contours, hier = cv2.findContours(m, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hier is None:
        return mask
    limit = share * int(mask.sum())
    small = [c for c, hh in zip(contours, hier[0], strict=True)
             if hh[3] >= 0 and cv2.contourArea(c) < limit]
    if not small:
        return mask
    cv2.drawContours(m, small, -1, 1, thickness=cv2.FILLED)
    return m > 0


def grain(rgb: np.ndarray) -> float:
    """The 90th percentile of the 3x3 brightness range over the frame (every other pixel)."""
    v = hsv_image(rgb)[..., 2]
    return float(np.percentile(cv2.morphologyEx(v, cv2.MORPH_GRADIENT, _SQUARE3)[::2, ::2], 90))


_LAST: list = []  # (rgb, heights, view) of the last call: one frame is asked about many times


def _frozen(a: np.ndarray | None) -> bool:
    return a is None or not a.flags.writeable


def view(rgb: np.ndarray, heights: np.ndarray | None = None) -> SceneView:
    """The SceneView of a frame, reusing the last one when asked about the same read-only
    arrays again (matching, perception and the keypoint check all look at one frame)."""
    if _LAST and _LAST[0] is rgb and _LAST[1] is heights:
        return _LAST[2]
    out = SceneView.build(rgb, heights)
    if _frozen(rgb) and _frozen(heights):
        _LAST[:] = [rgb, heights, out]
    return out

