"""Pixels to robot coordinates: camera pose from the ArUco marker, depth back-projection, offsets.

Frames: the camera frame is OpenCV's (x right, y down, z forward). The marker frame has its
origin at the marker centre, x to the marker's right, y to its top and z out of its face, so for
a marker lying face up on the table z is the height above the table. The robot base frame is
the marker frame shifted by the template's `marker_to_base` offset (axes parallel).
"""

from __future__ import annotations

import functools
import hashlib
import threading

import cv2
import numpy as np

from app.errors import MarkerNotFound, PartNotFound
from app.pipeline.cell import CellInfo, Frame

# The detector thresholds each pixel against its neighbourhood's mean minus a constant (7 by
# default). A dark thing touching the marker (a box's shadow, its dark side) then joins the
# black border into one blob that is no square; a larger constant keeps only the near-black
# border, so a frame without the marker at the default is searched again with these.
THRESHOLD_CONSTANTS = (7.0, 30.0, 45.0)


@functools.lru_cache(maxsize=8)
def _detector(dictionary_name: str, threshold_constant: float = 7.0) -> cv2.aruco.ArucoDetector:
    """An ArUco detector with sub-pixel corner refinement (pose accuracy hinges on the corners)."""
    try:
        dict_id = getattr(cv2.aruco, dictionary_name)
    except AttributeError as exc:
        raise MarkerNotFound(f"unknown ArUco dictionary {dictionary_name!r}") from exc
    params = cv2.aruco.DetectorParameters()
    params.adaptiveThreshConstant = threshold_constant
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.cornerRefinementWinSize = 5
    params.cornerRefinementMinAccuracy = 0.01
    params.cornerRefinementMaxIterations = 50
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(dict_id), params)


def _edge_points(gray: np.ndarray, a: np.ndarray, b: np.ndarray, outward: np.ndarray,
                 reach: float, n: int = 24) -> np.ndarray:
    """Sub-pixel points of the dark-to-light step along the side a-b (half-level crossings)."""
    offs = np.arange(-reach, reach + 1e-9, 0.25)
    fr = np.linspace(0.15, 0.85, n)  # away from the corners, where the two sides' blur mixes
    base = a[None, :] + fr[:, None] * (b - a)[None, :]
    xy = base[:, None, :] + offs[None, :, None] * outward[None, None, :]
    prof = cv2.remap(gray, xy[..., 0].astype(np.float32), xy[..., 1].astype(np.float32),
                     cv2.INTER_LINEAR)
    pts = []
    for i in range(n):
        row = prof[i]
        lo, hi = float(row[:3].mean()), float(row[-3:].mean())
        if hi - lo < 20:  # no clear black border against a lighter surround here
            continue
        level = 0.5 * (lo + hi)
        k = np.flatnonzero((row[:-1] < level) & (row[1:] >= level))
        if k.size != 1:
            continue
        j = int(k[0])
        s = offs[j] + (level - row[j]) / (row[j + 1] - row[j]) * (offs[j + 1] - offs[j])
        pts.append(base[i] + s * outward)
    return np.asarray(pts, np.float64)


def refine_corners(gray: np.ndarray, corners: np.ndarray, bits: int) -> np.ndarray:
    """Corners as intersections of lines fitted to the four sides' sub-pixel edge points.

    cornerSubPix is built for checkerboard (X) corners and pulls the L-shaped outer corners of a
    marker inwards by a few tenths of a pixel, which is centimetres of depth for a small marker;
    fitting the straight sides and intersecting them removes that bias.
    """
    g = gray.astype(np.float32)
    centre = corners.mean(axis=0)
    side = float(np.mean(np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1)))
    reach = float(np.clip(0.4 * side / (bits + 2), 1.0, 4.0))  # stay inside the border bit
    lines = []
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        d = (b - a) / np.linalg.norm(b - a)
        out = np.array([d[1], -d[0]])
        if out @ (a - centre) < 0:
            out = -out
        pts = _edge_points(g, a, b, out, reach)
        if len(pts) < 5:
            return corners
        vx, vy, x0, y0 = cv2.fitLine(pts.astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        lines.append(np.cross([x0, y0, 1.0], [x0 + vx, y0 + vy, 1.0]))
    refined = []
    for i in range(4):
        x = np.cross(lines[i - 1], lines[i])  # side (i-1, i) meets side (i, i+1) at corner i
        if abs(x[2]) < 1e-12:
            return corners
        refined.append(x[:2] / x[2])
    out_c = np.asarray(refined)
    # A refinement that moved a corner by more than a bit is a failure, not an improvement.
    if np.abs(out_c - corners).max() > max(2.0, side / (bits + 2)):
        return corners
    return out_c


def marker_corners(rgb: np.ndarray, dictionary_name: str, marker_id: int) -> np.ndarray:
    """The (4, 2) image corners of the marker (TL, TR, BR, BL of the marker face)."""
    gray = cv2.cvtColor(np.ascontiguousarray(rgb[..., :3], dtype=np.uint8), cv2.COLOR_RGB2GRAY)
    seen: set[int] = set()
    for constant in THRESHOLD_CONSTANTS:
        detector = _detector(dictionary_name, constant)
        corners, ids, _ = detector.detectMarkers(gray)
        if ids is not None and marker_id in ids.ravel():
            k = int(np.flatnonzero(ids.ravel() == marker_id)[0])
            found = np.asarray(corners[k], np.float64).reshape(4, 2)
            return refine_corners(gray, found, detector.getDictionary().markerSize)
        seen |= set() if ids is None else {int(i) for i in ids.ravel()}
    raise MarkerNotFound(
        f"ArUco marker {marker_id} ({dictionary_name}) not visible; saw ids {sorted(seen)}")


def marker_object_points(length: float) -> np.ndarray:
    """The marker face's corners in its own frame (TL, TR, BR, BL), metres."""
    h = length / 2.0
    return np.array([(-h, h, 0.0), (h, h, 0.0), (h, -h, 0.0), (-h, -h, 0.0)], np.float64)


def _rays(uv: np.ndarray, K: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Viewing rays (N, 3) with z = 1 through undistorted pixel positions."""
    norm = cv2.undistortPoints(uv.reshape(-1, 1, 2).astype(np.float64), K, dist).reshape(-1, 2)
    return np.column_stack([norm, np.ones(len(norm))])


# The plane is fitted to the marker and the bare table around it (the marker lies on it): at
# 2.5 times the marker's size a sensor's depth noise and disparity steps tilt it five times less
# than on the marker alone. What stands there is no plane and is trimmed.
PLANE_REACH = 2.5
PLANE_SAMPLES = 6000
# Something standing in that reach (a box beside the marker) can hold many of its pixels:
# a least-squares start would tilt towards it, so the plane is first found by sampling
# (RANSAC), with inliers this close to it, then refined on them.
PLANE_TRIES = 60
PLANE_INLIER_M = 0.006
# A marker a few tens of pixels wide still gives PnP a tilt within a few degrees; a depth plane
# further off than this from it is some other surface (depth lost on the marker, a box filling
# the reach), and PnP's pose is kept.
PLANE_PNP_AGREE_DEG = 12.0


def _dominant_plane(pts: np.ndarray) -> np.ndarray:
    """The points on the plane most of them share (seeded sampling, so frames repeat)."""
    rng = np.random.default_rng(0)
    best, best_count = pts, 0
    for _ in range(PLANE_TRIES):
        a, b, c = pts[rng.choice(len(pts), 3, replace=False)]
        normal = np.cross(b - a, c - a)
        norm = float(np.linalg.norm(normal))
        if norm < 1e-12:
            continue
        inliers = np.abs((pts - a) @ (normal / norm)) <= PLANE_INLIER_M
        count = int(inliers.sum())
        if count > best_count:
            best, best_count = pts[inliers], count
    return best


# The plane poses of the last few markers seen, by everything they were computed from: while
# the camera and the table around the marker do not move, every frame of a job finds the same
# corners and the same depth there, and the fit (a seeded sampling) would give the same pose.
_PLANES: dict[bytes, tuple[np.ndarray, np.ndarray] | None] = {}
_PLANES_LOCK = threading.Lock()
PLANES_KEPT = 8


def _plane_pose(corners: np.ndarray, depth: np.ndarray, K: np.ndarray, dist: np.ndarray,
                length: float) -> tuple[np.ndarray, np.ndarray] | None:
    """`_fit_plane_pose`, looked up first among the last poses found from the same inputs."""
    reach = np.round(corners.mean(axis=0) + PLANE_REACH * (corners - corners.mean(axis=0)))
    (u0, v0), (u1, v1) = reach.min(axis=0).astype(int), reach.max(axis=0).astype(int)
    patch = depth[max(v0, 0):max(v1 + 1, 0), max(u0, 0):max(u1 + 1, 0)]
    key = hashlib.blake2b(b"".join((
        np.ascontiguousarray(corners, np.float64).tobytes(), np.ascontiguousarray(patch).tobytes(),
        str(patch.dtype).encode(), np.asarray(K, np.float64).tobytes(),
        np.asarray(dist, np.float64).tobytes(), np.float64(length).tobytes(),
        np.asarray(depth.shape).tobytes())), digest_size=16).digest()
    with _PLANES_LOCK:
        known = key in _PLANES
        pose = _PLANES.get(key)
    if not known:
        pose = _fit_plane_pose(corners, depth, K, dist, length)
        with _PLANES_LOCK:
            if len(_PLANES) >= PLANES_KEPT:
                _PLANES.pop(next(iter(_PLANES)))
            _PLANES[key] = pose
    return None if pose is None else (pose[0].copy(), pose[1].copy())


def _fit_plane_pose(corners: np.ndarray, depth: np.ndarray, K: np.ndarray, dist: np.ndarray,
                    length: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Pose from the depth of the marker's plane (its pixels and the table's around it) and
    its corners' rays.

    A marker a few tens of pixels wide gives PnP a tilt that is off by a degree or more, which
    is centimetres half a metre away; the depth of thousands of pixels fixes the plane far
    better, and the corners then only need to give the position and the turn within it.
    """
    centre = corners.mean(axis=0)
    poly = np.zeros(depth.shape, np.uint8)
    cv2.fillConvexPoly(poly, np.round(centre + PLANE_REACH * (corners - centre)).astype(np.int32),
                       1)
    vs, us = np.nonzero(poly)
    step = max(1, int(np.sqrt(len(vs) / PLANE_SAMPLES)))  # enough pixels, not all of them
    vs, us = vs[::step * step], us[::step * step]
    z = depth[vs, us].astype(np.float64)
    ok = np.isfinite(z) & (z > 0)
    if ok.sum() < 30:
        return None
    pts = _dominant_plane(_rays(np.column_stack([us[ok], vs[ok]]), K, dist) * z[ok, None])
    for _ in range(3):  # trim what is still not the plane (a cable, a depth dropout)
        mean = pts.mean(axis=0)
        normal = np.linalg.svd(pts - mean, full_matrices=False)[2][2]
        res = np.abs((pts - mean) @ normal)
        pts = pts[res <= max(3.0 * 1.4826 * float(np.median(res)), 1e-4)]
    if len(pts) < 30:
        return None
    mean = pts.mean(axis=0)
    normal = np.linalg.svd(pts - mean, full_matrices=False)[2][2]
    rays = _rays(corners, K, dist)
    q = rays * ((normal @ mean) / (rays @ normal))[:, None]  # the corners on that plane
    obj = marker_object_points(length)
    # Kabsch: the rotation that best turns the marker's corner layout into the measured one.
    u, _, vt = np.linalg.svd((obj - obj.mean(axis=0)).T @ (q - q.mean(axis=0)))
    d = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(vt.T @ u.T)))])
    R = vt.T @ d @ u.T
    return R, q.mean(axis=0) - R @ obj.mean(axis=0)


def marker_pose(
    rgb: np.ndarray,
    K: np.ndarray,
    dist: np.ndarray | None,
    dictionary_name: str,
    marker_id: int,
    length: float,
    *,
    depth: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Camera-from-marker rotation (3, 3) and translation (3,) in metres; MarkerNotFound.

    With a depth image the marker's plane comes from its pixels' depth (much more accurate for
    a small marker); without one, with too little valid depth on it, or with a depth plane
    that disagrees with PnP's by more than PLANE_PNP_AGREE_DEG, from solvePnP alone.
    """
    img = marker_corners(rgb, dictionary_name, marker_id)
    K = np.asarray(K, np.float64)
    dist = np.zeros(5) if dist is None else np.asarray(dist, np.float64)
    ok, rvec, tvec = cv2.solvePnP(marker_object_points(length), img, K, dist,
                                  flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok:
        raise MarkerNotFound(f"solvePnP failed for ArUco marker {marker_id}")
    R, _ = cv2.Rodrigues(rvec)
    if depth is not None:
        pose = _plane_pose(img, depth, K, dist, length)
        if pose is not None and _angle_deg(pose[0][:, 2], R[:, 2]) <= PLANE_PNP_AGREE_DEG:
            return pose
    return R, tvec.reshape(3)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """The angle between two directions, in degrees."""
    cos = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def depth_at(
    depth: np.ndarray, u: float, v: float, *, radius: int = 2, max_radius: int = 8
) -> float:
    """Median of the valid depths in a window around (u, v), growing it until one is valid."""
    h, w = depth.shape
    iu, iv = int(round(u)), int(round(v))
    if not (0 <= iu < w and 0 <= iv < h):
        raise PartNotFound(f"pixel ({u:.1f}, {v:.1f}) is outside the {w}x{h} depth image")
    r = radius
    while r <= max_radius:
        win = depth[max(iv - r, 0):iv + r + 1, max(iu - r, 0):iu + r + 1]
        good = win[np.isfinite(win) & (win > 0)]
        if good.size:
            return float(np.median(good))
        r *= 2
    raise PartNotFound(f"no valid depth within {max_radius} px of ({u:.1f}, {v:.1f})")


def backproject(
    u: float, v: float, depth: np.ndarray, K: np.ndarray, *, radius: int = 2
) -> np.ndarray:
    """The camera-frame point (3,) seen at pixel (u, v), using a robust (median) depth."""
    z = depth_at(depth, u, v, radius=radius)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    return np.array([(u - cx) * z / fx, (v - cy) * z / fy, z], np.float64)


def camera_to_marker(p_cam: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A camera-frame point in the marker frame: R^T (p_cam - t)."""
    return R.T @ (np.asarray(p_cam, np.float64).reshape(3) - np.asarray(t, np.float64).reshape(3))


def to_base(
    p_marker: np.ndarray, marker_to_base: tuple[float, float, float], table_z: float = 0.0
) -> tuple[float, float, float]:
    """Marker frame to robot base: shift x, y by the offset; z is the surface height above the
    table plus the table's height in the base frame (`table_z`: 0 for a base standing on the
    table, below 0 for one on a pedestal)."""
    return (float(p_marker[0] + marker_to_base[0]), float(p_marker[1] + marker_to_base[1]),
            float(p_marker[2] + table_z))


Pose = tuple[np.ndarray, np.ndarray]


def frame_pose(frame: Frame, info: CellInfo) -> Pose:
    """Camera-from-marker pose of this frame (found anew in every frame: the camera may move)."""
    return marker_pose(frame.rgb, frame.K, frame.dist, info.marker_dictionary, info.marker_id,
                       info.marker_length, depth=frame.depth)


def pixel_to_base(u: float, v: float, frame: Frame, info: CellInfo,
                  pose: Pose | None = None) -> tuple[float, float, float]:
    """The robot-base point of the surface seen at pixel (u, v) of a frame."""
    R, t = pose or frame_pose(frame, info)
    p_cam = backproject(u, v, frame.depth, frame.K)
    return to_base(camera_to_marker(p_cam, R, t), info.marker_to_base, info.table_z or 0.0)


def surface_heights(frame: Frame, info: CellInfo, pose: Pose | None = None) -> np.ndarray:
    """Height (m) above the marker plane of the surface seen at every pixel; NaN where no depth.

    Raw depth is a poor "which part is on top" cue for an oblique camera (a far part is deeper
    than a near one at the same height); height in the marker frame is the right one.
    """
    R, t = pose or frame_pose(frame, info)
    h, w = frame.depth.shape
    # A sensor marks a pixel without depth as 0, NaN or inf: all of them are no surface here.
    z = np.where(np.isfinite(frame.depth) & (frame.depth > 0), frame.depth, np.nan)
    z = z.astype(np.float32)
    fx, fy, cx, cy = frame.K[0, 0], frame.K[1, 1], frame.K[0, 2], frame.K[1, 2]
    # z of R^T (p - t): the marker's normal (R's third column) dotted with p - t; a row of u
    # against a column of v (float32 is ample for millimetres at a few metres).
    n = R[:, 2]
    ray = (n[0] * ((np.arange(w, dtype=np.float32) - cx) / fx)[None, :]
           + n[1] * ((np.arange(h, dtype=np.float32) - cy) / fy)[:, None] + n[2])
    return (ray.astype(np.float32) * z - np.float32(n @ np.asarray(t, np.float64))
            ).astype(np.float32)
