"""Text in a drawing through Tesseract (Debian's `tesseract-ocr`, called as a program).

Optional at run time: without the `tesseract` binary (or with ACTFLEX_OCR=0) `available()` is
False and the decoder names parts from shape, place and the task alone. Tesseract's start-up
costs more than reading a few labels, so all text lines of a drawing go into one image (a column
of crops) and one call, and the words come back to their crops by position.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

TIMEOUT_S = 10.0
LINE_GAP = 14  # px of white between crops in the column
TARGET_HEIGHT = 30  # px: crops are scaled so text is about this tall (Tesseract's sweet spot)


@dataclass
class TextLine:
    """A line of text found in the drawing: its box in the working image and what it says."""

    box: tuple[int, int, int, int]  # x0, y0, x1, y1
    text: str = ""
    conf: float = 0.0


@lru_cache(maxsize=1)
def tesseract() -> str | None:
    """Path of the tesseract program, or None when OCR is off or not installed."""
    if os.environ.get("ACTFLEX_OCR", "1").strip().lower() in ("0", "false", "off", "no"):
        return None
    return shutil.which("tesseract")


def available() -> bool:
    """Whether text in drawings can be read."""
    return tesseract() is not None


def read_lines(gray: np.ndarray, lines: list[TextLine]) -> list[TextLine]:
    """Fill in the text of every line box (one Tesseract call); lines it cannot read stay ''."""
    exe = tesseract()
    if exe is None or not lines:
        return lines
    crops, spans = [], []
    y = LINE_GAP
    for line in lines:
        x0, y0, x1, y1 = line.box
        pad = max(3, (y1 - y0) // 3)
        crop = gray[max(0, y0 - pad):y1 + pad, max(0, x0 - pad):x1 + pad]
        f = min(3.0, max(1.0, TARGET_HEIGHT / max(1, y1 - y0)))
        if f > 1.0:
            crop = cv2.resize(crop, None, fx=f, fy=f, interpolation=cv2.INTER_CUBIC)
        crops.append(crop)
        spans.append((y, y + crop.shape[0]))
        y += crop.shape[0] + LINE_GAP
    width = max(c.shape[1] for c in crops) + 2 * LINE_GAP
    column = np.full((y, width), 255, np.uint8)
    for crop, (top, bottom) in zip(crops, spans, strict=True):
        column[top:bottom, LINE_GAP:LINE_GAP + crop.shape[1]] = crop
    ok, png = cv2.imencode(".png", column)
    if not ok:
        return lines
    try:
        out = subprocess.run([exe, "stdin", "stdout", "--psm", "6", "tsv"], input=png.tobytes(),
                             capture_output=True, timeout=TIMEOUT_S, check=False,
                             env={**os.environ, "OMP_THREAD_LIMIT": "1"})
    except (OSError, subprocess.TimeoutExpired):
        return lines
    words: list[list[tuple[float, str, float]]] = [[] for _ in lines]
    for row in out.stdout.decode("utf-8", "replace").splitlines()[1:]:
        cols = row.split("\t")
        if len(cols) < 12 or not cols[11].strip():
            continue
        left, top, h, conf = int(cols[6]), int(cols[7]), int(cols[9]), float(cols[10])
        centre = top + h / 2
        for k, (a, b) in enumerate(spans):
            if a <= centre < b:
                words[k].append((left, cols[11].strip(), conf))
                break
    for line, found in zip(lines, words, strict=True):
        found.sort()
        line.text = " ".join(w for _, w, _ in found)
        line.conf = float(np.mean([c for _, _, c in found])) if found else 0.0
    return lines
