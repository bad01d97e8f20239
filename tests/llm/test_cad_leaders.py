"""Leader lines on synthetic drawings: the part a callout names is where its stroke ends."""

import cv2
import numpy as np

from app.llm.symbolic.drawing.leaders import leader_target, strokes, thin_strokes

TEXT_H = 12


def _sheet(fills: list[tuple[tuple[int, int, int, int], int]]) -> tuple[np.ndarray, list]:
    """A light page with filled, outlined boxes (x0, y0, x1, y1, grey) and their masks."""
    gray = np.full((400, 640), 245, np.uint8)
    masks = []
    for (x0, y0, x1, y1), tone in fills:
        cv2.rectangle(gray, (x0, y0), (x1, y1), tone, -1)
        cv2.rectangle(gray, (x0, y0), (x1, y1), 20, 2)
        mask = np.zeros(gray.shape, bool)
        mask[y0:y1 + 1, x0:x1 + 1] = True
        masks.append(mask)
    return gray, masks


def _leader(gray: np.ndarray, start: tuple[int, int], end: tuple[int, int]) -> None:
    """A thin antialiased leader with a dot at its end."""
    cv2.line(gray, start, end, 30, 1, cv2.LINE_AA)
    cv2.circle(gray, end, 3, 30, -1, cv2.LINE_AA)


def test_a_stroke_over_a_dark_fill_is_seen_and_the_fill_is_not():
    gray, _ = _sheet([((100, 100, 400, 300), 90)])
    cv2.line(gray, (50, 200), (350, 200), 20, 1)
    thin = thin_strokes(gray, 4)
    assert thin[200, 60] and thin[200, 250]  # on paper and on the dark fill
    assert not thin[150:180, 150:350].any()  # the fill itself is no stroke


def test_the_leader_names_the_part_it_ends_on_past_the_one_it_crosses():
    gray, masks = _sheet([((200, 120, 330, 260), 170), ((360, 140, 520, 240), 200)])
    box = (560, 184, 580, 196)  # a callout at the right; its leader crosses part 1 into part 0
    _leader(gray, (556, 190), (260, 190))
    assert leader_target(strokes(gray, masks, TEXT_H), box) == 0


def test_a_leader_that_fades_into_a_black_part_names_that_part():
    gray, masks = _sheet([((300, 120, 450, 260), 25), ((100, 120, 250, 260), 160)])
    box = (560, 184, 580, 196)
    cv2.line(gray, (556, 190), (300, 190), 30, 1, cv2.LINE_AA)  # as dark as the part it enters
    assert leader_target(strokes(gray, masks, TEXT_H), box) == 0


def test_stacked_callouts_each_name_their_own_part():
    gray, masks = _sheet([((200, 60, 400, 150), 180), ((200, 230, 400, 330), 140)])
    upper, lower = (40, 164, 60, 176), (40, 198, 60, 210)  # 22 px apart, leaders diverge
    _leader(gray, (64, 170), (300, 100))
    _leader(gray, (64, 204), (300, 280))
    seen = strokes(gray, masks, TEXT_H)
    assert leader_target(seen, upper) == 0
    assert leader_target(seen, lower) == 1


def test_a_leader_drawn_at_a_slight_slope_is_followed_to_its_end():
    gray, masks = _sheet([((150, 150, 300, 260), 200), ((320, 150, 470, 260), 200)])
    box = (20, 114, 60, 126)
    _leader(gray, (64, 120), (400, 160))  # 7 degrees down, over part 0 into part 1
    assert leader_target(strokes(gray, masks, TEXT_H), box) == 1


def test_an_outline_beside_a_label_is_no_leader():
    gray, masks = _sheet([((120, 100, 420, 300), 200)])
    box = (60, 94, 100, 106)  # a label by the part's top-left corner, with no leader
    assert leader_target(strokes(gray, masks, TEXT_H), box) is None
