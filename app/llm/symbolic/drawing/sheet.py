"""Where on a picture the drawing is: a photographed page is found and flattened to a rectangle,
and a screenshot of a CAD program is cut down to its 3D viewport (toolbars, the model tree and
the status bar are chrome, not parts). A plain drawing is its own sheet.

Both are geometry of the picture, not of any drawing style: a page is the one large four-sided
region that differs from the surroundings at the picture's edges (a desk) and holds all else
that does; a program's panels are bands split from the viewport by straight edges that run
all the way across.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from app.llm.symbolic.drawing.page import working_size

PROBE_SIDE = 512  # px: the long side the page and panel searches work at (speed)
MIN_PAGE = 0.2  # of the picture: a smaller bright quadrilateral is a part, not a page
MIN_VIEWPORT = 0.3  # of the picture: the viewport is the largest panel, at least this big
CORNER = 0.2  # of the viewport's width and height: where view widgets sit
EDGE_RUN = 0.92  # a panel edge runs across this much of its band (a few px of icons aside)


@dataclass
class Sheet:
    """The page (rectified when photographed) and, inside it, the figure region parts are
    searched in; text is read on the whole page."""

    page: np.ndarray
    figure: tuple[int, int, int, int]  # x0, y0, x1, y1 in the page
    how: str = "drawing"  # drawing, photo (a page rectified), screenshot (a viewport cut from
    # a program's chrome) or framed (a frame's margin cut off)

    def figure_rgb(self) -> np.ndarray:
        """The pixels of the figure region."""
        x0, y0, x1, y1 = self.figure
        return self.page[y0:y1, x0:x1]

    def page_box(self, box: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
        """A box in the figure region as a box on the whole page."""
        x0, y0 = self.figure[:2]
        return box[0] + x0, box[1] + y0, box[2] + x0, box[3] + y0

    def on_page(self, mask: np.ndarray) -> np.ndarray:
        """A mask of the figure region placed on the whole page."""
        x0, y0, x1, y1 = self.figure
        out = np.zeros(self.page.shape[:2], bool)
        out[y0:y1, x0:x1] = mask
        return out


def without_view_widgets(blobs: list, shape: tuple[int, int]) -> list:
    """A viewport's parts without its widgets: the view cube and the axis triad sit small in
    a corner of the 3D view, where an exploded figure (centred by the program) never does."""
    h, w = shape
    kept = []
    for b in blobs:
        x0, y0, x1, y1 = b.bbox
        corner = (x1 <= CORNER * w or x0 >= (1 - CORNER) * w) and \
            (y1 <= CORNER * h or y0 >= (1 - CORNER) * h)
        if not (corner and b.area < 0.03 * h * w):
            kept.append(b)
    return kept


def find_sheet(rgb: np.ndarray, larger: Callable[[], np.ndarray] | None = None) -> Sheet:
    """The drawing in a picture: a photographed page rectified, a screenshot's viewport.

    `larger` gives the picture at a higher resolution: a photographed page fills only part
    of the picture, so it is warped from that one, to the working size of a drawing of its
    own (its small letters, blurred, stay readable)."""
    page = rectified_page(rgb, larger)
    how = "drawing" if page is rgb else "photo"
    box = viewport(page)
    h, w = page.shape[:2]
    if box != (0, 0, w, h):
        how = "screenshot" if _chrome_around(page, box) else "framed"
    return Sheet(page, box, how)


def _chrome_around(page: np.ndarray, box: tuple[int, int, int, int]) -> bool:
    """Whether what lies outside a panel is a program's chrome (bars and panels of another
    fill than the view) rather than the margin of a frame drawn on the paper or a tinted band
    of the page itself (a parts box): chrome borders the panel on two sides or more."""
    x0, y0, x1, y1 = box
    h, w = page.shape[:2]
    lab = cv2.cvtColor(np.ascontiguousarray(page[::4, ::4]), cv2.COLOR_RGB2LAB).astype(np.float32)
    inside = lab[y0 // 4:y1 // 4, x0 // 4:x1 // 4]
    rim = np.concatenate([inside[:2].reshape(-1, 3), inside[-2:].reshape(-1, 3),
                          inside[:, :2].reshape(-1, 3), inside[:, -2:].reshape(-1, 3)])
    view = np.median(rim, axis=0)
    bands = [lab[:y0 // 4], lab[y1 // 4:], lab[:, :x0 // 4], lab[:, x1 // 4:]]
    sizes = [y0 / h, 1 - y1 / h, x0 / w, 1 - x1 / w]
    chrome = 0
    for band, size in zip(bands, sizes, strict=True):
        if size < 0.02 or not band.size:
            continue
        fill = np.median(band.reshape(-1, 3), axis=0)
        # Another fill than the view's, if only just (a dark theme's panels are nearly the
        # view's tone); a frame's margin is the paper itself.
        if np.linalg.norm(fill - view) >= 4:
            chrome += 1
    return chrome >= 2


def _probe_rgb(rgb: np.ndarray) -> tuple[np.ndarray, float]:
    """A small copy of the picture and the factor back to full size."""
    h, w = rgb.shape[:2]
    f = min(1.0, PROBE_SIDE / max(h, w))
    small = cv2.resize(rgb, (max(1, round(w * f)), max(1, round(h * f))),
                       interpolation=cv2.INTER_AREA) if f < 1.0 else rgb
    return np.ascontiguousarray(small), 1.0 / f


def _probe(rgb: np.ndarray) -> tuple[np.ndarray, float]:
    """A small grey copy of the picture and the factor back to full size."""
    small, back = _probe_rgb(rgb)
    return cv2.cvtColor(small, cv2.COLOR_RGB2GRAY), back


def rectified_page(rgb: np.ndarray, larger: Callable[[], np.ndarray] | None = None
                   ) -> np.ndarray:
    """A page photographed on a surface of another colour (a desk), warped flat; the picture
    itself otherwise. The page is the one four-sided region that differs from the colour at
    the picture's edges and holds everything that does: in a drawing, parts stand apart on
    the paper, so no single four-sided shape holds them all. Either may be the lighter one (a
    blueprint on a wooden desk)."""
    small, back = _probe_rgb(rgb)
    h, w = small.shape[:2]
    lab = cv2.cvtColor(small, cv2.COLOR_RGB2LAB).astype(np.float32)
    edge = np.concatenate([lab[:3].reshape(-1, 3), lab[-3:].reshape(-1, 3),
                           lab[:, :3].reshape(-1, 3), lab[:, -3:].reshape(-1, 3)])
    dist = np.linalg.norm(lab - np.median(edge, axis=0), axis=2)
    dist = cv2.GaussianBlur(dist, (5, 5), 0)
    scaled = np.clip(dist * 2.0, 0, 255).astype(np.uint8)
    _, far = cv2.threshold(scaled, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    if not far.any() or far.all() or dist[far > 0].mean() - dist[far == 0].mean() < 20:
        return rgb  # nothing stands out from the edge colour: a plain drawing or a blank
    far = cv2.morphologyEx(far, cv2.MORPH_CLOSE, np.ones((9, 9), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(far, connectivity=4)
    if n < 2:
        return rgb
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    region = (labels == k).astype(np.uint8)
    border = np.concatenate([region[0], region[-1], region[:, 0], region[:, -1]])
    if border.mean() > 0.5 or region.sum() < MIN_PAGE * h * w:
        return rgb
    contours, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    hull = cv2.convexHull(max(contours, key=cv2.contourArea))
    inside = cv2.fillConvexPoly(np.zeros((h, w), np.uint8), hull.reshape(-1, 2), 1) > 0
    if (far[~inside] > 0).sum() > 0.03 * (far > 0).sum():
        return rgb  # something else differs from the edges too: parts on paper, not a page
    paper = lab[inside]
    if (np.linalg.norm(paper - np.median(paper, axis=0), axis=1) < 12).mean() < 0.5:
        return rgb  # a page is mostly its paper; a figure of touching parts is not
    quad = cv2.approxPolyDP(hull, 0.02 * cv2.arcLength(hull, True), True).reshape(-1, 2)
    if len(quad) != 4:
        quad = cv2.boxPoints(cv2.minAreaRect(hull)).reshape(-1, 2)
    if cv2.contourArea(quad.astype(np.float32)) < 0.85 * cv2.contourArea(hull):
        return rgb  # not four-sided
    if _upright(quad.astype(np.float32)):
        return rgb  # a panel on a screen (a CAD viewport), which viewport() cuts; not a photo
    if larger is None:
        return _warp_flat(rgb, quad.astype(np.float32) * back)
    source = larger()
    page = _warp_flat(source, quad.astype(np.float32) * back * (source.shape[1] / rgb.shape[1]))
    return working_size(page)


def _upright(quad: np.ndarray) -> bool:
    """Whether every side of a four-sided shape runs within a degree of the picture's axes."""
    sides = np.roll(quad, -1, axis=0) - quad
    angles = np.degrees(np.arctan2(np.abs(sides[:, 1]), np.abs(sides[:, 0])))
    return bool(np.all(np.minimum(angles, 90 - angles) <= 1.0))


def _warp_flat(rgb: np.ndarray, quad: np.ndarray) -> np.ndarray:
    """The four-sided region of a picture warped to an upright rectangle, edges trimmed."""
    corners = _clockwise(quad)
    top, right = np.linalg.norm(corners[1] - corners[0]), np.linalg.norm(corners[2] - corners[1])
    bottom, left = np.linalg.norm(corners[2] - corners[3]), np.linalg.norm(corners[3] - corners[0])
    out_w, out_h = int(max(top, bottom)), int(max(left, right))
    target = np.float32([[0, 0], [out_w, 0], [out_w, out_h], [0, out_h]])
    warp = cv2.getPerspectiveTransform(corners, target)
    page = cv2.warpPerspective(np.ascontiguousarray(rgb), warp, (out_w, out_h),
                               flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE)
    inset = max(2, int(0.01 * min(out_w, out_h)))  # the page's edge and the desk's last pixels
    return page[inset:out_h - inset, inset:out_w - inset]


def _clockwise(pts: np.ndarray) -> np.ndarray:
    """Four corners ordered top-left, top-right, bottom-right, bottom-left."""
    s, d = pts.sum(axis=1), pts[:, 0] - pts[:, 1]
    return np.float32([pts[np.argmin(s)], pts[np.argmax(d)], pts[np.argmax(s)],
                       pts[np.argmin(d)]])


def viewport(rgb: np.ndarray) -> tuple[int, int, int, int]:
    """The largest panel between straight edges that run all the way across (a CAD program's
    3D view between its toolbar, model tree and status bar); the whole picture when none do.

    Edges are sought across the picture's full width first, then across the full height of
    the band they leave, then across that band's width again: a tree panel's edge runs from
    the toolbar to the status bar, not across the whole screenshot. A part's outline never
    runs the whole way across."""
    gray, back = _probe(rgb)
    h, w = gray.shape
    g = gray.astype(np.int16)
    # A step in tone between rows y - 1 and y + 2 (a panel's edge), and a thin separator line
    # between two panels of about one tone (a dark theme's 1-px rule).
    step_y, line_y = np.zeros((h - 1, w), bool), np.zeros((h - 1, w), bool)
    step_y[1:-1] = np.abs(g[3:] - g[:-3]) >= 12
    line_y[1:-2] = _thin_line(g[:-4], g[2:-2], g[4:])
    step_x, line_x = np.zeros((h, w - 1), bool), np.zeros((h, w - 1), bool)
    step_x[:, 1:-1] = np.abs(g[:, 3:] - g[:, :-3]) >= 12
    line_x[:, 1:-2] = _thin_line(g[:, :-4], g[:, 2:-2], g[:, 4:])
    # An edge drawn a pixel off in some rows (antialiasing, a gradient) is still one edge.
    edge_y = cv2.dilate((step_y | line_y).astype(np.uint8), np.ones((3, 1), np.uint8)) > 0
    edge_x = cv2.dilate((step_x | line_x).astype(np.uint8), np.ones((1, 3), np.uint8)) > 0
    x0, y0, x1, y1 = 0, 0, w, h
    for _ in range(2):
        y0, y1 = _widest_gap(step_y[y0:y1 - 1, x0:x1].mean(axis=1),
                             edge_y[y0:y1 - 1, x0:x1].mean(axis=1), y0, y1)
        x0, x1 = _widest_gap(step_x[y0:y1, x0:x1 - 1].mean(axis=0),
                             edge_x[y0:y1, x0:x1 - 1].mean(axis=0), x0, x1)
    area = (x1 - x0) * (y1 - y0)
    if area >= 0.97 * h * w or area < MIN_VIEWPORT * h * w:
        return 0, 0, rgb.shape[1], rgb.shape[0]
    pad = 2  # leave the edge line itself out
    full_h, full_w = rgb.shape[:2]
    return (min(full_w, int((x0 + pad) * back)), min(full_h, int((y0 + pad) * back)),
            min(full_w, int((x1 - pad) * back)), min(full_h, int((y1 - pad) * back)))


def _thin_line(before: np.ndarray, at: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Where a pixel differs from both pixels two away in the same sense (a thin line, lighter
    or darker than what lies either side of it)."""
    a, b = at - before, at - after
    return ((a >= 10) & (b >= 10)) | ((a <= -10) & (b <= -10))


def _widest_gap(steps: np.ndarray, edges: np.ndarray, lo: int, hi: int) -> tuple[int, int]:
    """The widest span between edges that cover the whole band (or the band's ends): steps in
    tone, and edges that are steps or thin lines in places when there are a few of them
    (grid paper rules dozens)."""
    hits = set(np.nonzero(steps >= EDGE_RUN)[0])
    # Grid lines behind parts are cut by them: count every long one to tell a grid.
    if len(_runs_of(np.nonzero(edges >= 0.5)[0])) <= 6:
        hits |= {int(p) for p in np.nonzero(edges >= EDGE_RUN)[0]}
    cuts = [lo, *(lo + int(p) + 1 for p in sorted(hits)), hi]
    spans = [(b - a, a, b) for a, b in zip(cuts, cuts[1:], strict=False)]
    _, a, b = max(spans)
    return a, b


def _runs_of(positions: np.ndarray) -> list[list[int]]:
    """Consecutive positions grouped (one line may be two pixels wide)."""
    runs: list[list[int]] = []
    for p in positions:
        if runs and p - runs[-1][-1] <= 2:
            runs[-1].append(int(p))
        else:
            runs.append([int(p)])
    return runs
