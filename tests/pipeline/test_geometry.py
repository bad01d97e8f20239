"""Pixels to robot coordinates on a synthetic pinhole camera looking at an ArUco marker."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from app.errors import MarkerNotFound
from app.pipeline.cell import CellInfo, Frame
from app.pipeline.geometry import backproject, camera_to_marker, marker_pose, pixel_to_base, to_base

W, H = 640, 480
K = np.array([[560.0, 0, 319.5], [0, 560.0, 239.5], [0, 0, 1]])
L = 0.08  # marker side, metres
SS = 4  # supersampling factor for anti-aliased rendering


def look_at(eye: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-from-world (R, t) for an OpenCV camera (x right, y down, z forward)."""
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])  # rows: camera axes in world coordinates
    return R, -R @ eye


def render(R: np.ndarray, t: np.ndarray, *, marker_id: int = 7, box_h: float = 0.0,
           box: tuple[float, float, float, float] = (0.10, 0.05, 0.30, 0.20)) -> Frame:
    """An RGB-D frame of a table (the marker plane, z = 0) with the marker and a raised box top."""
    tag = cv2.aruco.generateImageMarker(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), marker_id, 600, borderBits=1)
    pad = 150  # white quiet zone around the black square
    tag = cv2.copyMakeBorder(tag, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    n = 600
    # Tag pixel centre p spans marker coords X = -L/2 + (p - pad + 0.5) L / n (Y flipped).
    s = L / n
    A = np.array([[s, 0, -L / 2 + (0.5 - pad) * s], [0, -s, L / 2 - (0.5 - pad) * s], [0, 0, 1]])
    Ks = K.copy()
    Ks[:2] *= SS
    Ks[0, 2] += (SS - 1) / 2  # low-res pixel centre u sits at SS*u + (SS-1)/2 in high-res pixels
    Ks[1, 2] += (SS - 1) / 2
    Hm = Ks @ np.column_stack([R[:, 0], R[:, 1], t]) @ A
    big = cv2.warpPerspective(tag, Hm, (W * SS, H * SS), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=190)
    gray = cv2.resize(big, (W, H), interpolation=cv2.INTER_AREA)
    rgb = np.repeat(gray[..., None], 3, axis=2)
    # Depth: intersect each pixel's ray with the table, or with the box top where it is hit.
    uu, vv = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    rays = np.stack([(uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], np.ones_like(uu)], -1)
    nrm = R[:, 2]  # marker z axis in the camera frame

    def plane_depth(h: float) -> np.ndarray:
        return float(nrm @ (t + h * nrm)) / (rays @ nrm)

    depth = plane_depth(0.0)
    if box_h > 0:
        d_top = plane_depth(box_h)
        pts = (rays * d_top[..., None] - t) @ R  # R^T (p - t), row-wise
        on = (pts[..., 0] >= box[0]) & (pts[..., 0] <= box[2]) & (pts[..., 1] >= box[1]) & (
            pts[..., 1] <= box[3])
        depth = np.where(on, d_top, depth)
        rgb[on] = (40, 80, 200)
    return Frame(rgb=rgb, depth=depth.astype(np.float32), K=K)


def project(p: np.ndarray, R: np.ndarray, t: np.ndarray) -> tuple[float, float]:
    c = R @ p + t
    return K[0, 0] * c[0] / c[2] + K[0, 2], K[1, 1] * c[1] / c[2] + K[1, 2]


POSES = [
    (np.array([0.0, -0.6, 0.9]), np.array([0.05, 0.05, 0.0])),
    (np.array([0.35, -0.45, 0.7]), np.array([0.1, 0.1, 0.0])),
    (np.array([-0.2, 0.5, 1.1]), np.array([0.0, 0.1, 0.0])),
]


@pytest.mark.parametrize("use_depth", [False, True])
@pytest.mark.parametrize(("eye", "target"), POSES)
def test_marker_pose_recovers_the_camera_within_5mm(eye: np.ndarray, target: np.ndarray,
                                                    use_depth: bool) -> None:
    R, t = look_at(eye, target)
    frame = render(R, t)
    R_est, t_est = marker_pose(frame.rgb, K, frame.dist, "DICT_4X4_50", 7, L,
                               depth=frame.depth if use_depth else None)
    assert np.linalg.norm(t_est - t) < 0.005
    angle = np.degrees(np.arccos(np.clip((np.trace(R_est.T @ R) - 1) / 2, -1, 1)))
    assert angle < 1.0
    # The camera centre in the marker frame: what a camera pose is for.
    assert np.linalg.norm(-R_est.T @ t_est - eye) < 0.01


@pytest.mark.parametrize("use_depth", [False, True])
@pytest.mark.parametrize(("eye", "target"), POSES)
def test_backproject_and_camera_to_marker_recover_a_point(eye: np.ndarray, target: np.ndarray,
                                                          use_depth: bool) -> None:
    R, t = look_at(eye, target)
    frame = render(R, t, box_h=0.12)
    R_est, t_est = marker_pose(frame.rgb, K, frame.dist, "DICT_4X4_50", 7, L,
                               depth=frame.depth if use_depth else None)
    for p in (np.array([0.2, 0.12, 0.12]), np.array([0.15, -0.1, 0.0])):
        u, v = project(p, R, t)
        p_est = camera_to_marker(backproject(u, v, frame.depth, K), R_est, t_est)
        assert np.linalg.norm(p_est - p) < 0.005, (p, p_est)


def test_pixel_to_base_applies_the_template_offset() -> None:
    R, t = look_at(*POSES[0])
    frame = render(R, t, box_h=0.12)
    info = CellInfo(robot="panda", robot_card="", primitives=["pick_and_place"],
                    marker_dictionary="DICT_4X4_50", marker_id=7, marker_length=L,
                    marker_to_base=(-0.4, -0.8, 0.05), deposit=(0.0, 0.7, 0.5), reach=0.85)
    u, v = project(np.array([0.2, 0.12, 0.12]), R, t)
    x, y, z = pixel_to_base(u, v, frame, info)
    assert np.allclose((x, y, z), (0.2 - 0.4, 0.12 - 0.8, 0.12), atol=0.005)


def test_marker_pose_falls_back_to_pnp_without_valid_depth_on_the_marker() -> None:
    R, t = look_at(*POSES[1])
    frame = render(R, t)
    blind = np.full_like(frame.depth, np.inf)
    R_est, t_est = marker_pose(frame.rgb, K, None, "DICT_4X4_50", 7, L, depth=blind)
    assert np.linalg.norm(t_est - t) < 0.005


def test_backproject_ignores_invalid_depth_around_the_pixel() -> None:
    depth = np.full((20, 20), 1.0, np.float32)
    depth[10, 10] = np.inf
    depth[9, 10] = 0.0
    depth[11, 11] = 7.0  # an outlier the median must ignore
    p = backproject(10.0, 10.0, depth, K)
    assert p[2] == pytest.approx(1.0)
    assert p[0] == pytest.approx((10 - K[0, 2]) / K[0, 0])


def test_to_base_keeps_the_surface_height() -> None:
    assert to_base(np.array([0.1, 0.2, 0.03]), (-0.4, -0.9, 0.02)) == pytest.approx(
        (-0.3, -0.7, 0.03))


def test_missing_or_other_marker_raises() -> None:
    R, t = look_at(*POSES[0])
    frame = render(R, t, marker_id=3)
    with pytest.raises(MarkerNotFound, match=r"7.*\[3\]"):
        marker_pose(frame.rgb, K, None, "DICT_4X4_50", 7, L)
    with pytest.raises(MarkerNotFound):
        marker_pose(np.full((H, W, 3), 190, np.uint8), K, None, "DICT_4X4_50", 7, L)


def test_the_marker_plane_is_fitted_once_for_the_same_frame_region(monkeypatch):
    """A job's frames show the marker where it was: its plane pose is looked up, not fitted
    again, and a changed depth around it is fitted anew."""
    from app.pipeline import geometry

    fits = []
    real = geometry._fit_plane_pose
    monkeypatch.setattr(geometry, "_fit_plane_pose",
                        lambda *a: (fits.append(1), real(*a))[1])
    monkeypatch.setattr(geometry, "_PLANES", {})
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    corners = np.array([[300.0, 220], [340, 220], [340, 260], [300, 260]])
    depth = np.full((480, 640), 0.8, np.float32)
    first = geometry._plane_pose(corners, depth, K, np.zeros(5), 0.04)
    again = geometry._plane_pose(corners, depth.copy(), K, np.zeros(5), 0.04)
    assert len(fits) == 1 and np.allclose(first[0], again[0]) and np.allclose(first[1], again[1])
    again[0][0, 0] = 99.0  # a caller's change does not reach the kept pose
    assert geometry._plane_pose(corners, depth, K, np.zeros(5), 0.04)[0][0, 0] != 99.0
    depth[200:280, 280:360] = 0.79  # the table around the marker moved
    geometry._plane_pose(corners, depth, K, np.zeros(5), 0.04)
    assert len(fits) == 2


def test_a_base_on_a_pedestal_sees_the_table_below_it():
    """z in the base frame is the surface's height above the table plus the table's height in
    the base frame: 0 for a base on the table (every built-in robot), -0.1 on a 10 cm
    pedestal."""
    surface = np.array([0.1, 0.2, 0.05])
    assert to_base(surface, (-0.4, -0.8, 0.05)) == pytest.approx((-0.3, -0.6, 0.05))
    assert to_base(surface, (-0.4, -0.8, 0.05), -0.1) == pytest.approx((-0.3, -0.6, -0.05))
