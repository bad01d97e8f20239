"""A printed page photographed with a phone: desk, perspective, uneven light, blur and noise."""

from __future__ import annotations

import cv2
import numpy as np
from looks import img_of
from PIL import Image


def _desk(size, rng) -> np.ndarray:
    """A darker desk surface: wood grain, grey laminate or a green cutting mat."""
    w, h = size
    kind = rng.choice(["wood", "grey", "mat"])
    base = {"wood": (105, 70, 45), "grey": (78, 78, 84), "mat": (45, 80, 60)}[kind]
    low = cv2.resize(rng.normal(0, 1, (8, 8)), (w, h), interpolation=cv2.INTER_CUBIC)
    img = np.asarray(base, float) * (1 + 0.08 * low[..., None])
    if kind == "wood":
        yy = np.arange(h)[:, None] + 25 * low
        img *= (1 + 0.07 * np.sin(yy / rng.uniform(6, 14)))[..., None]
    if kind == "mat":
        step = int(w / 30)
        img[::step] += 30
        img[:, ::step] += 30
    return img


def photograph(page: Image.Image, rng) -> Image.Image:
    """The page photographed with a phone on a desk: skewed, unevenly lit, blurred, noisy."""
    src = np.asarray(page, float)
    ph, pw = src.shape[:2]
    k = rng.uniform(1.12, 1.3)
    w, h = int(pw * k), int(ph * k)
    desk = _desk((w, h), rng)
    corners = np.float32([[0, 0], [pw, 0], [pw, ph], [0, ph]])
    cx, cy, s = w / 2, h / 2, rng.uniform(0.86, 0.94) / k
    ang = np.radians(rng.uniform(-9, 9))
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    dst = (corners - [pw / 2, ph / 2]) * s * k
    dst = dst @ rot.T + [cx, cy] + rng.uniform(-0.065, 0.065, (4, 2)) * [w, h]
    mat = cv2.getPerspectiveTransform(corners, np.float32(dst))
    warped = cv2.warpPerspective(src, mat, (w, h), flags=cv2.INTER_AREA)
    mask = cv2.warpPerspective(np.ones((ph, pw), np.float32), mat, (w, h))
    shade = cv2.GaussianBlur(mask, (0, 0), w * 0.012)
    shade = np.roll(shade, (int(h * 0.012), int(w * 0.008)), axis=(0, 1))
    out = desk * (1 - 0.55 * shade[..., None])
    out = out * (1 - mask[..., None]) + warped * mask[..., None]
    yy, xx = np.mgrid[0:h, 0:w] / max(w, h)
    light = 1.0 + rng.uniform(-0.18, 0.18) * (xx - 0.5) + rng.uniform(-0.18, 0.18) * (yy - 0.5)
    spot = np.exp(-((xx - rng.uniform(0.2, 0.8)) ** 2 + (yy - rng.uniform(0.2, 0.8)) ** 2) / 0.15)
    light = light * rng.uniform(0.78, 0.9) + 0.16 * spot
    out = out * light[..., None] * np.array([1.0, rng.uniform(0.95, 1.0), rng.uniform(0.86, 0.97)])
    out = cv2.GaussianBlur(out, (0, 0), rng.uniform(0.6, 1.4))
    out += rng.normal(0, rng.uniform(2, 6), out.shape)
    return img_of(out)
