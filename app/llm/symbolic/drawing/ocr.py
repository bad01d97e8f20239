"""Text in a drawing through Tesseract (Debian's `tesseract-ocr`).

Optional at run time: without the `tesseract` program (or with ACTFLEX_OCR=0) `available()` is
False and the decoder names parts from shape, place and the task alone. All text lines of a
drawing go into one image (a column of crops) and one recognition, and the words come back to
their crops by position.

Tesseract's start-up (loading its English model and tables: 0.1 s of CPU, two thirds of a call
on a drawing's labels) costs more than reading the labels, so the engine is Debian's
libtesseract loaded into the process once and kept (one per process, used under a lock): a
worker decodes many drawings. Where the library cannot be loaded (or ACTFLEX_OCR=cli) each
drawing runs the `tesseract` program instead; both give the same words (the same library, the
same settings: `--psm 6`, TSV).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import shutil
import subprocess
import threading
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from app.config import fresh_settings

TIMEOUT_S = 10.0
LINE_GAP = 14  # px of white between crops in the column
TARGET_HEIGHT = 30  # px: crops are scaled so text is about this tall (Tesseract's sweet spot)
PSM_SINGLE_BLOCK = 6  # the column is one block of text lines
LIBRARY = "libtesseract.so.5"


@dataclass
class TextLine:
    """A line of text found in the drawing: its box in the working image and what it says."""

    box: tuple[int, int, int, int]  # x0, y0, x1, y1
    text: str = ""
    conf: float = 0.0


def setting() -> str:
    """The OCR setting (ACTFLEX_OCR), read afresh: tests and tools switch it per process."""
    return fresh_settings().ocr


@lru_cache(maxsize=1)
def tesseract() -> str | None:
    """Path of the tesseract program, or None when OCR is off or not installed."""
    if setting() in ("0", "false", "off", "no"):
        return None
    return shutil.which("tesseract")


def available() -> bool:
    """Whether text in drawings can be read."""
    return tesseract() is not None


class _Engine:
    """One initialised libtesseract handle (English, one block of text, TSV out)."""

    def __init__(self, lib: ctypes.CDLL):
        self.lib, self.pid, self.lock = lib, os.getpid(), threading.Lock()
        self.handle = lib.TessBaseAPICreate()
        if not self.handle or lib.TessBaseAPIInit3(self.handle, None, b"eng") != 0:
            raise OSError("libtesseract could not load its English model")
        lib.TessBaseAPISetPageSegMode(self.handle, PSM_SINGLE_BLOCK)
        atexit.register(self.close)

    def tsv(self, gray: np.ndarray) -> str:
        """Tesseract's TSV rows (no header line) for a grey image."""
        gray = np.ascontiguousarray(gray, np.uint8)
        lib = self.lib
        with self.lock:
            lib.TessBaseAPISetImage(self.handle, gray.ctypes.data, gray.shape[1], gray.shape[0],
                                    1, gray.strides[0])
            text = lib.TessBaseAPIGetTsvText(self.handle, 0)
            try:
                return ctypes.string_at(text).decode("utf-8", "replace") if text else ""
            finally:
                if text:
                    lib.TessDeleteText(text)
                lib.TessBaseAPIClear(self.handle)

    def close(self) -> None:
        """Free the engine (at exit: libtesseract complains of leaks otherwise)."""
        with self.lock:
            if self.handle and os.getpid() == self.pid:
                self.lib.TessBaseAPIEnd(self.handle)
                self.lib.TessBaseAPIDelete(self.handle)
            self.handle = None


def _load_library() -> ctypes.CDLL:
    """libtesseract with its OpenMP runtime capped at one thread. Its LSTM asks for four
    threads per layer; on a worker's one core the extra threads spin-wait and quadruple the
    CPU of a recognition (the program is run with OMP_THREAD_LIMIT=1 for the same reason).
    The cap is read once, when the runtime loads: if something loaded it earlier without the
    cap, the library is not used."""
    os.environ.setdefault("OMP_THREAD_LIMIT", "1")
    lib = ctypes.CDLL(LIBRARY)
    try:
        limit = ctypes.CDLL("libgomp.so.1").omp_get_thread_limit()
    except (OSError, AttributeError):
        limit = 1  # built without GNU OpenMP: no threads to cap
    if limit != 1:
        raise OSError(f"OpenMP allows {limit} threads; the tesseract program is used instead")
    p, i, s = ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p
    for name, args, res in (("TessBaseAPICreate", [], p), ("TessBaseAPIInit3", [p, s, s], i),
                            ("TessBaseAPISetPageSegMode", [p, i], None),
                            ("TessBaseAPISetImage", [p, p, i, i, i, i], None),
                            ("TessBaseAPIGetTsvText", [p, i], p), ("TessDeleteText", [p], None),
                            ("TessBaseAPIClear", [p], None), ("TessBaseAPIEnd", [p], None),
                            ("TessBaseAPIDelete", [p], None)):
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    return lib


_engine_lock = threading.Lock()
_engines: dict[int, _Engine | None] = {}  # by process id: a forked child makes its own


def engine() -> _Engine | None:
    """The process's in-process engine, or None when OCR is off, ACTFLEX_OCR=cli, or the
    library cannot be loaded (then the program is run per drawing)."""
    if tesseract() is None or setting() == "cli":
        return None
    pid = os.getpid()
    with _engine_lock:
        if pid not in _engines:
            try:
                _engines[pid] = _Engine(_load_library())
            except (OSError, AttributeError):
                _engines[pid] = None
        return _engines[pid]


def _tsv_by_program(exe: str, gray: np.ndarray) -> str:
    """Tesseract's TSV rows (no header line) from the `tesseract` program, '' on failure."""
    ok, png = cv2.imencode(".png", gray)
    if not ok:
        return ""
    try:
        out = subprocess.run([exe, "stdin", "stdout", "--psm", str(PSM_SINGLE_BLOCK), "tsv"],
                             input=png.tobytes(), capture_output=True, timeout=TIMEOUT_S,
                             check=False, env={**os.environ, "OMP_THREAD_LIMIT": "1"})
    except (OSError, subprocess.TimeoutExpired):
        return ""
    return "\n".join(out.stdout.decode("utf-8", "replace").splitlines()[1:])


def recognise(gray: np.ndarray) -> str:
    """Tesseract's TSV rows for a grey image (in-process engine, else the program)."""
    exe = tesseract()
    if exe is None:
        return ""
    eng = engine()
    return eng.tsv(gray) if eng is not None else _tsv_by_program(exe, gray)


def read_lines(gray: np.ndarray, lines: list[TextLine]) -> list[TextLine]:
    """Fill in the text of every line box (one recognition); lines it cannot read stay ''."""
    if tesseract() is None or not lines:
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
    words: list[list[tuple[float, str, float]]] = [[] for _ in lines]
    for row in recognise(column).splitlines():
        cols = row.split("\t")
        if len(cols) < 12 or not cols[11].strip() or not cols[0].isdigit():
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
