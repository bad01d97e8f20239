"""The learned part finder: a small U-Net (segmenter.onnx, trained by `actflex train-decoder` on
sheets of learn/sheets.py) labels each pixel of the drawing seen at 320 px as paper, a part's
inside or a border between two parts. The insides, cut apart at the borders, are the parts;
their colours and shapes are then read from the drawing's own pixels (parts.describe), as
the rule-based finder (regions.py) does.

It runs with onnxruntime on one thread; combine.py sets its parts against the rules' (the
default, ACTFLEX_DECODER=both), ACTFLEX_DECODER=learned uses it alone.
"""

from __future__ import annotations

import threading
from pathlib import Path

import cv2
import numpy as np

from app.config import fresh_settings
from app.llm.symbolic.drawing.page import ink
from app.llm.symbolic.drawing.parts import Found, describe_mask

MODEL = Path(__file__).with_name("segmenter.onnx")
SIDE = 320  # px: the long side the network was trained at
MIN_AREA = 0.0006  # share of the 320-px sheet: smaller insides are specks, not parts
# Averaging with the mirror image's answer made borders a little more whole, at a second pass
# (0.15-0.2 s of a 4000 px decode); the tuning sets scored the same without it (-0.004).
MIRROR = False
FG_THRESHOLD = 24.0  # grey levels from the paper that count as ink (for refusals)

_lock = threading.Lock()
_session = None


def setting() -> str:
    """Which part finder the decoder uses (ACTFLEX_DECODER), read afresh."""
    return fresh_settings().decoder


def load():
    """The ONNX session, loaded once per process."""
    global _session
    with _lock:
        if _session is None:
            import onnxruntime as ort

            options = ort.SessionOptions()
            options.intra_op_num_threads = 1
            options.inter_op_num_threads = 1
            options.enable_cpu_mem_arena = False  # a decode's memory cap counts what it holds
            _session = ort.InferenceSession(str(MODEL), options,
                                            providers=["CPUExecutionProvider"])
        return _session


def classes(rgb: np.ndarray) -> np.ndarray:
    """Per-pixel class (0 paper, 1 inside, 2 border) of the drawing seen at SIDE px, from the
    network's scores (with MIRROR, averaged with those of its mirror image)."""
    h, w = rgb.shape[:2]
    scale = SIDE / max(h, w)
    size = (max(16, round(w * scale)), max(16, round(h * scale)))
    small = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    ph, pw = (-small.shape[0]) % 16, (-small.shape[1]) % 16
    padded = np.pad(small, ((0, ph), (0, pw), (0, 0)), mode="edge")
    x = (padded.astype(np.float32) / 255.0 - 0.5).transpose(2, 0, 1)[None]
    run = load().run
    logits = run(None, {"sheet": x})[0][0]
    if MIRROR:
        mirrored = run(None, {"sheet": np.ascontiguousarray(x[..., ::-1])})[0][0]
        logits = logits + mirrored[..., ::-1]
    return logits.argmax(0)[: small.shape[0], : small.shape[1]].astype(np.uint8)


def instance_map(cls: np.ndarray) -> np.ndarray:
    """Part ids (0 for paper) from the classes: connected insides, borders given to the part
    beside them; a piece of border far from any inside (a thin part) is a part of its own."""
    min_area = max(12, int(MIN_AREA * cls.size))
    ids = _pieces(cls == 1, min_area, 0)
    part = cls > 0
    for _ in range(6):  # borders are two pixels wide, thicker where unsure: grow into them
        grown = cv2.dilate(ids.astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int32)
        ids = np.where((ids == 0) & part, grown, ids)
    rest = _pieces(part & (ids == 0), min_area, int(ids.max()))
    return np.where(rest > 0, rest, ids)


def _pieces(mask: np.ndarray, min_area: int, first: int) -> np.ndarray:
    """Connected pieces of a mask at least `min_area` px, numbered from first + 1."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8),
                                                           connectivity=4)
    keep = np.zeros(n, np.int32)
    big = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= min_area]
    keep[big] = first + 1 + np.arange(len(big))
    return keep[labels]


def part_ids(rgb: np.ndarray) -> np.ndarray:
    """Part ids (0 for paper) at the drawing's own size."""
    h, w = rgb.shape[:2]
    ids = instance_map(classes(rgb)).astype(np.float32)
    return cv2.resize(ids, (w, h), interpolation=cv2.INTER_NEAREST).astype(np.int32)


def find_parts(rgb: np.ndarray) -> Found:
    """The parts of a drawing (its figure, RGB) found by the network, described from the
    drawing's own pixels; the paper's noise and ink as regions.find_parts gives them."""
    full = part_ids(rgb)
    smooth = cv2.medianBlur(np.ascontiguousarray(rgb), 3)
    blobs = [describe_mask(smooth, full == part) for part in range(1, int(full.max()) + 1)]
    inked, noise = ink(smooth, FG_THRESHOLD)
    solid = float((full > 0).sum()) / max(1.0, float(inked.sum()))
    return Found([b for b in blobs if b is not None], noise, float(inked.mean()), min(1.0, solid))
