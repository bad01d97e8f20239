"""Boxed text panels: parts-list tables, letter legends, toy-style parts boxes and title blocks."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

FONT_DIR = "/usr/share/fonts/truetype/"
FAMILIES = [
    ("liberation/LiberationSans-Regular.ttf", "liberation/LiberationSans-Bold.ttf"),
    ("liberation/LiberationSansNarrow-Regular.ttf", "liberation/LiberationSansNarrow-Bold.ttf"),
    ("liberation/LiberationSerif-Regular.ttf", "liberation/LiberationSerif-Bold.ttf"),
    ("liberation/LiberationMono-Regular.ttf", "liberation/LiberationMono-Bold.ttf"),
    ("dejavu/DejaVuSans.ttf", "dejavu/DejaVuSans-Bold.ttf"),
    ("dejavu/DejaVuSansCondensed.ttf", "dejavu/DejaVuSansCondensed-Bold.ttf"),
    ("dejavu/DejaVuSerif.ttf", "dejavu/DejaVuSerif-Bold.ttf"),
    ("dejavu/DejaVuSansMono.ttf", "dejavu/DejaVuSansMono-Bold.ttf"),
]


@lru_cache(maxsize=128)
def font(path: str, size: int) -> ImageFont.FreeTypeFont:
    """A TrueType font from the system font folder."""
    return ImageFont.truetype(FONT_DIR + path, size)


@dataclass
class Ink:
    """The typography of one sheet: font family, base size, text colour and letter case."""

    family: tuple
    size: int
    rgb: tuple
    case: str

    def f(self, scale: float = 1.0, bold: bool = False) -> ImageFont.FreeTypeFont:
        """The sheet's font at a multiple of the base size."""
        return font(self.family[1 if bold else 0], max(9, int(round(self.size * scale))))

    def word(self, text: str) -> str:
        """Text in the sheet's letter case."""
        return {"upper": text.upper(), "title": text.title(), "lower": text.lower()}[self.case]

    def width(self, text: str, scale: float = 1.0, bold: bool = False) -> float:
        """Rendered width of a line of text."""
        return self.f(scale, bold).getlength(text)


def table(draw: ImageDraw.ImageDraw, xy, rows: list, ink: Ink, ruled: bool, fill=None) -> tuple:
    """A parts-list table with a bold header row; returns its (x0, y0, x1, y1)."""
    pad, rh = ink.size * 0.45, ink.size * 1.75
    widths = [max(ink.width(str(r[c]), bold=(i == 0)) for i, r in enumerate(rows)) + 2 * pad
              for c in range(len(rows[0]))]
    x0, y0 = xy
    x1, y1 = x0 + sum(widths), y0 + rh * len(rows)
    if fill is not None:
        draw.rectangle((x0, y0, x1, y1), fill=fill)
    lw = max(1, ink.size // 14)
    for i, row in enumerate(rows):
        x, y = x0, y0 + i * rh
        for c, cell in enumerate(row):
            draw.text((x + pad, y + rh / 2), str(cell), font=ink.f(bold=(i == 0)),
                      fill=ink.rgb, anchor="lm")
            x += widths[c]
        if ruled or i == 1:
            draw.line((x0, y, x1, y), fill=ink.rgb, width=lw * (2 if i == 1 else 1))
    draw.line((x0, y1, x1, y1), fill=ink.rgb, width=lw)
    if ruled:
        x = x0
        for w in [0] + widths:
            x += w
            draw.line((x, y0, x, y1), fill=ink.rgb, width=lw)
    return x0, y0, x1, y1


def table_size(rows: list, ink: Ink) -> tuple:
    """Width and height a table of these rows will take."""
    pad = ink.size * 0.45
    w = sum(max(ink.width(str(r[c]), bold=(i == 0)) for i, r in enumerate(rows)) + 2 * pad
            for c in range(len(rows[0])))
    return w, ink.size * 1.75 * len(rows)


def legend(draw: ImageDraw.ImageDraw, xy, lines: list, ink: Ink, framed: bool) -> tuple:
    """Letter legend lines ('A', 'Lid, red'); returns the box it took."""
    x0, y0 = xy
    lh, pad = ink.size * 1.6, ink.size * 0.6
    key_w = max(ink.width(k, bold=True) for k, _ in lines) + ink.size
    w = key_w + max(ink.width(t) for _, t in lines) + 2 * pad
    h = lh * len(lines) + 2 * pad
    if framed:
        draw.rectangle((x0, y0, x0 + w, y0 + h), outline=ink.rgb, width=max(1, ink.size // 14))
    for i, (key, text) in enumerate(lines):
        y = y0 + pad + lh * (i + 0.5)
        draw.text((x0 + pad, y), key, font=ink.f(bold=True), fill=ink.rgb, anchor="lm")
        draw.text((x0 + pad + key_w, y), text, font=ink.f(), fill=ink.rgb, anchor="lm")
    return x0, y0, x0 + w, y0 + h


def legend_size(lines: list, ink: Ink) -> tuple:
    """Width and height a legend of these lines will take."""
    key_w = max(ink.width(k, bold=True) for k, _ in lines) + ink.size
    return (key_w + max(ink.width(t) for _, t in lines) + 1.2 * ink.size,
            ink.size * 1.6 * len(lines) + 1.2 * ink.size)


def parts_box(canvas: Image.Image, rect, thumbs: list, counts: list, ink: Ink, rng) -> None:
    """A framed box of small part pictures, each with its count ('4x') beside it."""
    draw = ImageDraw.Draw(canvas)
    x0, y0, x1, y1 = [int(v) for v in rect]
    radius = int(ink.size * 0.8)
    fill = tuple(int(v) for v in rng.choice([(255, 255, 255), (255, 248, 225), (235, 243, 255)]))
    draw.rounded_rectangle((x0, y0, x1, y1), radius, fill=fill, outline=ink.rgb,
                           width=max(2, ink.size // 8))
    n = len(thumbs)
    horizontal = (x1 - x0) > (y1 - y0)
    cell = ((x1 - x0) / n, y1 - y0) if horizontal else (x1 - x0, (y1 - y0) / n)
    for i, ((rgb, alpha), count) in enumerate(zip(thumbs, counts, strict=True)):
        cx = x0 + (i * cell[0] if horizontal else 0)
        cy = y0 + (0 if horizontal else i * cell[1])
        th, tw = alpha.shape
        px, py = int(cx + ink.size * 0.6), int(cy + (cell[1] - th) / 2)
        tile = Image.fromarray(rgb)
        canvas.paste(tile, (px, py), Image.fromarray((alpha * 255).astype(np.uint8)))
        draw.text((px + tw + ink.size * 0.3, cy + cell[1] / 2), f"{count}x",
                  font=ink.f(1.25, bold=True), fill=ink.rgb, anchor="lm")


def title_block(draw: ImageDraw.ImageDraw, rect, fields: list, ink: Ink) -> None:
    """A ruled title block: a wide title row over a grid of labelled fields."""
    x0, y0, x1, y1 = rect
    lw = max(1, ink.size // 10)
    draw.rectangle(rect, outline=ink.rgb, width=lw * 2)
    title, rest = fields[0], fields[1:]
    ym = y0 + (y1 - y0) * 0.42
    draw.line((x0, ym, x1, ym), fill=ink.rgb, width=lw)
    draw.text((x0 + ink.size * 0.5, y0 + ink.size * 0.2), title[0], font=ink.f(0.6),
              fill=ink.rgb)
    scale = min(1.15, (x1 - x0 - 2 * ink.size) / max(ink.width(title[1], bold=True), 1))
    draw.text(((x0 + x1) / 2, (y0 + ym) / 2 + ink.size * 0.25), title[1],
              font=ink.f(scale, bold=True), fill=ink.rgb, anchor="mm")
    cols = (len(rest) + 1) // 2
    cw, rh = (x1 - x0) / cols, (y1 - ym) / 2
    for k, (label, value) in enumerate(rest):
        cx, cy = x0 + (k % cols) * cw, ym + (k // cols) * rh
        draw.rectangle((cx, cy, cx + cw, cy + rh), outline=ink.rgb, width=lw)
        draw.text((cx + ink.size * 0.3, cy + ink.size * 0.12), label, font=ink.f(0.5),
                  fill=ink.rgb)
        draw.text((cx + ink.size * 0.4, cy + rh - ink.size * 0.15), value, font=ink.f(0.85),
                  fill=ink.rgb, anchor="ls")


def title_fields(title: str, rng) -> list:
    """Plausible title-block entries for a drawing."""
    code = f"{rng.choice(['AX', 'DW', 'EV', 'PN'])}-{int(rng.integers(100, 9999)):04d}"
    date = f"20{int(rng.integers(18, 26))}-{int(rng.integers(1, 13)):02d}-" \
           f"{int(rng.integers(1, 29)):02d}"
    return [("TITLE", title.upper()), ("DWG NO.", code), ("SCALE", str(rng.choice(
        ["1:1", "1:2", "1:5", "2:1"]))), ("SHEET", "1 OF 1"), ("DATE", date),
        ("DRAWN", str(rng.choice(["J.K.", "M.R.", "A.L.", "T.S."]))), ("REV", str(
            rng.choice(["A", "B", "C"])))]
