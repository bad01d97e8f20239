"""The camera model of a randomised cell: the light a render is given, and what the sensor
does to a perfect render (optics, exposure, white balance, noise, JPEG; depth noise,
quantisation and missing returns). Per-job draws are fixed when a camera's model is made; the
noise of frame n is drawn from the seed, the view and n, so the same seed gives the same frames
byte for byte. Nothing here reads or feeds perception: the sim renders with these draws, and the
pipeline sees only the frames."""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from app.sim.knobs import ResolvedKnobs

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


def light_arguments(realism: ResolvedKnobs) -> dict[str, Any] | None:
    """getCameraImage's light arguments, or None for the renderer's own defaults (which
    must then never be passed: TinyRenderer keeps the last light a client was given)."""
    if not realism.active("light"):
        return None
    k, d = realism.knobs, realism.rng("light").uniform(-1.0, 1.0, size=6)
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


BANK_PAD = 64  # noise banks are this many pixels larger than the frame, each way


class Sensor:
    """One camera's light, colour and depth model; per-job draws fixed at construction, the
    noise of frame n drawn from the seed, the view and n.

    Per-pixel Gaussian noise costs more than the rest of the model together (a million draws
    a frame), so each camera draws one bank of it per job, BANK_PAD pixels larger than its
    frames, and frame n reads it at an offset drawn for n: 4096 distinct noise fields, each
    white, none read at the same place twice in a row.
    """

    def __init__(self, realism: ResolvedKnobs, view: str):
        self.realism, self.view = realism, view
        self.light = light_arguments(realism)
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
