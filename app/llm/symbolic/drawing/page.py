"""The page of a drawing: reading the image, scaling it to the working size, modelling the paper
(a robust quadratic fit per channel to the border, so white, tinted and gradient backgrounds all
work) and telling a picture that is not a readable drawing by its paper and ink."""

from __future__ import annotations

from io import BytesIO

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from app.errors import BadInput, TooLarge
from app.llm.symbolic.drawing.parts import Found

WORK_SIZE = (1024, 768)  # larger drawings are downscaled to cover this (speed)
PHOTO_SIZE = (2048, 1536)  # a photographed page is flattened from the picture read this large
MAX_WORK_PIXELS = 2_400_000  # keeps extreme aspect ratios fast
NOISY = 14.0  # grey levels of spread around the paper: noise or texture, not paper
BLANK_INK = 0.002  # of the picture differing from the paper: under this the page is blank
MIN_SIDE = 64  # px: a smaller image cannot show parts with faces and outlines


def load_rgb(image: bytes, at_least: tuple[int, int] | None = None) -> np.ndarray:
    """PNG/JPEG bytes as an RGB uint8 array; transparency is composited on white. With
    `at_least` (long, short side), a large JPEG is decoded at a reduced scale no smaller than
    that (its DCT decodes 1/2, 1/4 or 1/8 directly: several times faster than decode+resize),
    and a large PNG is halved (or quartered) as it is read."""
    try:
        img = Image.open(BytesIO(image))
        w, h = img.size
        f = max(at_least[0] / max(w, h), at_least[1] / min(w, h)) if at_least else 1.0
        if f < 0.5 and img.format == "JPEG":
            img.draft("RGB", (int(w * f) + 1, int(h * f) + 1))
        opaque = img.mode in ("RGB", "L") and "transparency" not in img.info
        if opaque and img.format == "PNG" and w * h > 4_000_000:
            # A large opaque PNG: OpenCV decodes straight into an array, without Pillow's
            # decode-convert-copy chain (a third of the time at 4000 px). Its reduced read
            # halves the image (2x2 means) when the working size allows, in place of the first
            # pyrDown, and the colour conversion then runs on a quarter of the pixels.
            flag = (cv2.IMREAD_REDUCED_COLOR_4 if f < 0.25 else
                    cv2.IMREAD_REDUCED_COLOR_2 if f < 0.5 else cv2.IMREAD_COLOR)
            bgr = cv2.imdecode(np.frombuffer(image, np.uint8), flag)
            if bgr is not None:
                return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        img.load()
    except Image.DecompressionBombError as exc:
        raise TooLarge(str(exc)) from exc
    except (UnidentifiedImageError, OSError) as exc:
        raise BadInput(f"not a readable image: {exc}") from exc
    if img.mode in ("RGBA", "LA", "PA") or "transparency" in img.info:
        rgba = img.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        img = Image.alpha_composite(white, rgba)
    return np.asarray(img.convert("RGB"))


def estimate_background(rgb: np.ndarray, border: int = 6) -> tuple[np.ndarray, float]:
    """Background per pixel (a quadratic surface per channel, fitted robustly to the border) and
    the noise level around it (robust spread of the border residuals, in grey levels)."""
    h, w = rgb.shape[:2]
    # Sample the border ring: all rows of the top and bottom strips, all columns of the sides.
    ys = np.concatenate([np.repeat(np.r_[0:border, h - border:h], w),
                         np.tile(np.arange(h), 2 * border)])
    xs = np.concatenate([np.tile(np.arange(w), 2 * border),
                         np.repeat(np.r_[0:border, w - border:w], h)])
    yn, xn = ys / h - 0.5, xs / w - 0.5
    design = np.stack([np.ones_like(xn), xn, yn, xn * xn, yn * yn, xn * yn], axis=1)
    values = rgb[ys, xs].astype(np.float64)
    keep = np.ones(len(values), bool)
    # Trim outliers (a part touching the border, a title running into it) and refit.
    for _ in range(3):
        a = design[keep]
        coef = np.linalg.solve(a.T @ a + 1e-9 * np.eye(6), a.T @ values[keep])
        resid = np.abs(values - design @ coef).max(axis=1)
        spread = 1.4826 * np.median(resid[keep]) + 1e-6
        keep = resid <= max(3.0 * spread, 6.0)
    # The surface is smooth: evaluate it on a coarse grid and let cv2 interpolate (fast).
    gh, gw = max(2, h // 8), max(2, w // 8)
    yy = ((np.arange(gh, dtype=np.float32) + 0.5) / gh - 0.5)[:, None, None]
    xx = ((np.arange(gw, dtype=np.float32) + 0.5) / gw - 0.5)[None, :, None]
    c = coef.astype(np.float32)
    grid = c[0] + xx * c[1] + yy * c[2] + xx * xx * c[3] + yy * yy * c[4] + xx * yy * c[5]
    return cv2.resize(grid, (w, h), interpolation=cv2.INTER_LINEAR), float(spread)


def ink(rgb: np.ndarray, threshold: float = 24.0) -> tuple[np.ndarray, float]:
    """Pixels that differ from the fitted paper by more than `threshold` grey levels (or four
    times the paper's noise), and that noise."""
    bg, noise = estimate_background(rgb)
    diff = cv2.absdiff(rgb.astype(np.float32), bg).max(axis=2)
    return diff > max(threshold, 4.0 * noise), noise


def working_size(rgb: np.ndarray) -> np.ndarray:
    """Downscale large drawings to cover WORK_SIZE (long x short side), for speed.

    Small drawings are kept as they are: their outlines and text are as thin as in large ones,
    and upscaling would thicken them into part-sized strokes."""
    h, w = rgb.shape[:2]
    f = min(1.0, max(WORK_SIZE[0] / max(h, w), WORK_SIZE[1] / min(h, w)))
    f = min(f, (MAX_WORK_PIXELS / (h * w)) ** 0.5)
    if f > 0.95:
        return rgb
    while f < 0.5:  # halve with pyrDown first: five times faster than area-averaging 12 MP
        rgb = cv2.pyrDown(rgb)
        f *= w / rgb.shape[1]
        h, w = rgb.shape[:2]
    size = (max(1, round(w * f)), max(1, round(h * f)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)


def hopeless(found: Found) -> bool:
    """Whether nothing in the picture can be read, words included: a blank page, or noise or
    texture everywhere."""
    return found.noise > NOISY or found.ink > 0.7 or found.ink < BLANK_INK


def unreadable(rgb: np.ndarray, found: Found) -> str | None:
    """Why a picture is not a drawing the decoder can read, or None if it is one.

    Only what truly cannot be read is refused: a blank page, and a picture with no part
    shapes in it (noise or texture everywhere). A photographed page, a dark or graded
    background and line art are drawings; their parts decide."""
    h, w = rgb.shape[:2]
    if len(found.blobs) >= 2:
        return None
    if found.noise > NOISY or found.ink > 0.7:
        return ("the picture is texture or noise everywhere: no part with an outline or a "
                "filled face stands out from it")
    if found.ink < BLANK_INK:
        return "the page is blank: nothing differs from the paper"
    return f"found {len(found.blobs)} part-sized shape(s) in the {w}x{h} image; nothing to remove"
