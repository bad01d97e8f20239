"""Line art closes its faces with strokes however wide blur makes them (synthetic pages)."""

import cv2
import numpy as np

from app.llm.symbolic.drawing.regions import find_parts, stroke_half_width


def _line_art(blur: float) -> np.ndarray:
    """Three outlined, unfilled boxes on a page lit unevenly, as a phone photo of a print."""
    h, w = 600, 800
    light = np.linspace(252, 236, w)[None, :] - np.linspace(0, 8, h)[:, None]
    page = np.repeat(light[..., None], 3, axis=2).astype(np.float32)
    for x0, y0, x1, y1 in ((80, 80, 300, 200), (420, 90, 700, 230), (200, 330, 560, 520)):
        cv2.rectangle(page, (x0, y0), (x1, y1), (30, 30, 30), 2)
    if blur:
        page = cv2.GaussianBlur(page, (0, 0), blur)
    return np.clip(page, 0, 255).astype(np.uint8)


def test_the_usual_stroke_is_measured_beside_a_wide_fill():
    ink = np.zeros((400, 600), bool)
    for y in range(40, 360, 40):
        ink[y:y + 5, 20:580] = True  # long strokes 5 px wide
    ink[150:300, 200:400] = True  # one wide fill
    assert stroke_half_width(ink) == 3


def test_sharp_line_art_boxes_are_three_parts():
    assert len(find_parts(_line_art(0)).blobs) == 3


def test_blurred_line_art_boxes_are_still_three_parts():
    # Blur widens the 2-3 px outlines past the opening that tells lines from filled faces.
    assert stroke_half_width(cv2.cvtColor(_line_art(1.6), cv2.COLOR_RGB2GRAY) < 200) >= 2
    assert len(find_parts(_line_art(1.6)).blobs) == 3
