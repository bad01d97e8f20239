"""Sheet looks: paper and blueprint backgrounds, service-manual bands, and model compositing."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from panels import FAMILIES, font
from PIL import Image, ImageDraw

LOOKS = ["clean-flat", "clean-lambert", "clean-no-outline", "cad-screenshot", "phone-photo",
         "blueprint", "line-art", "service-manual"]
COLOURLESS = {"blueprint", "line-art"}


@dataclass
class Look:
    """How one sheet is painted: background, drawing area, model shading and text colours."""

    name: str
    canvas: Image.Image
    area: tuple
    shading: object = "lambert"
    line: float = 2.0
    line_rgb: tuple = (25, 25, 28)
    ink: tuple = (25, 25, 28)
    fill: tuple | None = (255, 255, 255)
    inner: str = ""
    extras: dict = field(default_factory=dict)

    @property
    def colourless(self) -> bool:
        """Whether the parts' colours are invisible in the drawing itself."""
        return self.name in COLOURLESS or self.inner in COLOURLESS


def gradient(size, top, bottom, diagonal=False) -> np.ndarray:
    """An (h, w, 3) float image blending from the top colour to the bottom colour."""
    w, h = size
    t = np.linspace(0, 1, h)[:, None] * np.ones((1, w))
    if diagonal:
        t = 0.6 * t + 0.4 * np.linspace(0, 1, w)[None, :]
    return np.asarray(top, float) * (1 - t[..., None]) + np.asarray(bottom, float) * t[..., None]


def paper(size, rng, name) -> Look:
    """White or near-white paper for the clean and line-art looks."""
    w, h = size
    tone = float(rng.choice([255, 255, 252, 248]))
    bg = np.full((h, w, 3), tone)
    if name == "clean-no-outline" and rng.random() < 0.5:
        bg = gradient(size, (252, 252, 253), (226, 229, 234))
    m = 0.03 * w
    look = Look(name, img_of(bg), (m, m, w - m, h - m))
    s = w / 1000
    if name == "clean-flat":
        look.shading, look.line = "flat", s * rng.uniform(1.4, 3.2)
        look.line_rgb = tuple(int(v) for v in rng.choice([(15, 15, 15), (45, 45, 50)]))
    elif name == "clean-lambert":
        look.line, look.line_rgb = s * rng.uniform(0.9, 2.2), (40, 40, 45)
    elif name == "clean-no-outline":
        look.line = 0.0
    else:
        look.shading, look.line_rgb = (255, 255, 255), (0, 0, 0)
        look.line = s * rng.uniform(1.3, 2.8)
    return look


def keep_white_visible(look: Look, rng) -> None:
    """Give a white part something to stand out against when the look draws no outlines."""
    if look.name == "clean-no-outline":
        w, h = look.canvas.size
        look.canvas = img_of(gradient((w, h), (214, 218, 224), (168, 173, 182)))
    elif look.line == 0:
        look.line = look.canvas.size[0] / 1000 * rng.uniform(0.8, 1.2)


def blueprint(size, rng) -> Look:
    """A navy sheet with a faint grid, a border and light lines."""
    w, h = size
    navy = np.array([rng.uniform(18, 34), rng.uniform(44, 70), rng.uniform(100, 140)])
    bg = gradient(size, navy * 1.08, navy * 0.9, diagonal=True)
    step = int(w / rng.uniform(28, 45))
    bg[::step, :, :] += 14
    bg[:, ::step, :] += 14
    img = img_of(bg)
    d = ImageDraw.Draw(img)
    m = 0.02 * w
    light = (226, 236, 255)
    d.rectangle((m, m, w - m, h - m), outline=light, width=max(2, int(w / 600)))
    look = Look("blueprint", img, (2 * m, 2 * m, w - 2 * m, h - 2 * m), shading=tuple(
        np.clip(navy + 14, 0, 255)), line=w / 1000 * rng.uniform(1.3, 2.4), line_rgb=light,
        ink=light, fill=None)
    return look


def manual(size, rng, title) -> Look:
    """A service-manual page: gradient paper with a coloured header band and a footer."""
    w, h = size
    bg = gradient(size, (232, 238, 246), (255, 255, 255), diagonal=rng.random() < 0.5)
    img = img_of(bg)
    d = ImageDraw.Draw(img)
    band = tuple(int(v) for v in rng.choice([(20, 60, 120), (150, 25, 35), (45, 45, 50),
                                             (0, 105, 90)]))
    hb, fb = int(h * rng.uniform(0.05, 0.075)), int(h * rng.uniform(0.03, 0.04))
    d.rectangle((0, 0, w, hb), fill=band)
    d.rectangle((0, h - fb, w, h), fill=band)
    fam = FAMILIES[int(rng.integers(len(FAMILIES)))]
    d.text((0.03 * w, hb / 2), "SERVICE MANUAL", font=font(fam[1], int(hb * 0.45)),
           fill=(255, 255, 255), anchor="lm")
    d.text((0.97 * w, hb / 2), title.upper(), font=font(fam[0], int(hb * 0.36)),
           fill=(255, 255, 255), anchor="rm")
    section = f"{int(rng.integers(2, 9))}-{int(rng.integers(1, 9))}  DISASSEMBLY"
    d.text((0.03 * w, hb + 0.02 * h), section, font=font(fam[1], int(h * 0.024)),
           fill=band, anchor="lt")
    d.text((0.5 * w, h - fb / 2), f"- {int(rng.integers(5, 90))} -",
           font=font(fam[0], int(fb * 0.5)), fill=(255, 255, 255), anchor="mm")
    m = 0.03 * w
    look = Look("service-manual", img, (m, hb + 0.06 * h, w - m, h - fb - m))
    if rng.random() < 0.5:
        look.shading = "flat"
    look.line = w / 1000 * rng.uniform(1.0, 2.2)
    return look


def img_of(arr: np.ndarray) -> Image.Image:
    """A PIL RGB image from a float array."""
    return Image.fromarray(np.clip(arr, 0, 255).astype(np.uint8))


def composite(canvas: Image.Image, model, origin, shadow: float = 0.0) -> Image.Image:
    """Lay a rendered model onto the canvas at origin, with an optional soft drop shadow."""
    base = np.asarray(canvas, float).copy()
    h, w = model.alpha.shape
    x, y = int(origin[0]), int(origin[1])
    if shadow > 0:
        k = max(3, int(w * 0.02) | 1)
        sh = cv2.GaussianBlur(model.alpha, (k * 2 + 1, k * 2 + 1), 0)
        dx, dy = int(w * 0.012), int(h * 0.02)
        region = base[y + dy:y + dy + h, x + dx:x + dx + w]
        region *= (1 - shadow * sh[:region.shape[0], :region.shape[1], None])
    a = model.alpha[..., None]
    region = base[y:y + h, x:x + w]
    base[y:y + h, x:x + w] = region * (1 - a) + model.rgb * a
    return img_of(base)
