"""Cameras and a z-buffer polygon renderer with flat/Lambert shading and outline detection."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from solids import rot_x, rot_y

LIGHT = np.array([-0.45, 0.75, 0.55]) / np.linalg.norm([-0.45, 0.75, 0.55])


@dataclass
class Camera:
    """A projection: 'iso', 'dimetric', 'side' and 'oblique' are parallel, 'perspective' is not."""

    kind: str
    view: np.ndarray                 # world -> view rotation (view x right, y up, z to viewer)
    centre: np.ndarray
    dist: float = 0.0                # perspective: camera distance from centre
    shear: tuple = (0.0, 0.0)        # oblique: screen shift per unit of depth

    def project(self, p: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 3) screen x, screen y (up) and a depth key (small = near)."""
        v = (p - self.centre) @ self.view.T
        if self.kind == "perspective":
            zc = np.maximum(self.dist - v[:, 2], 1e-3)
            return np.c_[v[:, 0] * self.dist / zc, v[:, 1] * self.dist / zc, -1.0 / zc]
        if self.kind == "oblique":
            return np.c_[v[:, 0] - self.shear[0] * v[:, 2], v[:, 1] - self.shear[1] * v[:, 2],
                         -v[:, 2]]
        return np.c_[v[:, 0], v[:, 1], -v[:, 2]]

    def toward(self) -> np.ndarray:
        """Unit world direction from the scene towards the viewer."""
        d = np.array([self.shear[0], self.shear[1], 1.0]) if self.kind == "oblique" \
            else np.array([0.0, 0.0, 1.0])
        return self.view.T @ (d / np.linalg.norm(d))

    def facing(self, normal: np.ndarray, point: np.ndarray) -> bool:
        """Whether a face is turned towards the viewer (faces seen almost edge-on are not)."""
        if self.kind == "perspective":
            eye = self.centre + self.view.T @ np.array([0, 0, self.dist])
            ray = eye - point
            return float(np.dot(normal, ray)) > 0.015 * np.linalg.norm(ray)
        return float(np.dot(normal, self.toward())) > 0.015


def make_camera(kind: str, rng, centre, radius: float, axis=None) -> Camera:
    """A camera of the named kind with random angles looking at centre."""
    # A side view looks across the explode axis when one is given.
    sign = rng.choice([-1, 1])
    if kind == "iso":
        yaw, pitch = 45 * sign, 35.264
    elif kind == "dimetric":
        yaw = sign * (rng.uniform(15, 32) if rng.random() < 0.5 else rng.uniform(58, 75))
        pitch = rng.uniform(12, 28)
    elif kind == "side":
        yaws, pitch = rng.permutation([0, 90, -90, 180]), rng.uniform(0, 4)
        across = [y for y in yaws if axis is None or abs((rot_x(pitch) @ rot_y(y)).T[:, 2] @ axis)
                  < 0.2]
        yaw = (across or list(yaws))[0]
    elif kind == "oblique":
        k, a = rng.choice([0.5, 0.7, 1.0]), np.radians(rng.choice([30, 45]))
        return Camera(kind, rot_y(rng.uniform(-8, 8)), np.asarray(centre, float),
                      shear=(sign * k * np.cos(a), k * np.sin(a)))
    else:
        yaw, pitch = sign * rng.uniform(20, 60), rng.uniform(14, 34)
    view = rot_x(pitch) @ rot_y(yaw)
    dist = radius * rng.uniform(2.6, 4.5) if kind == "perspective" else 0.0
    return Camera(kind, view, np.asarray(centre, float), dist)


def fit(cam: Camera, parts: list, rect) -> tuple:
    """Scale and offset that centre the projected parts inside rect (x0, y0, x1, y1)."""
    pts = cam.project(np.vstack([p.points() for p in parts]))
    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    x0, y0, x1, y1 = rect
    s = min((x1 - x0) / max(hi[0] - lo[0], 1e-6), (y1 - y0) / max(hi[1] - lo[1], 1e-6))
    cx, cy = (lo + hi) / 2
    return s, (x0 + x1) / 2 - s * cx, (y0 + y1) / 2 + s * cy


def to_px(cam: Camera, pts: np.ndarray, tf: tuple) -> np.ndarray:
    """World points to pixel (x, y, key) with the fit tf = (scale, ox, oy)."""
    q = cam.project(np.asarray(pts, float))
    s, ox, oy = tf
    return np.c_[q[:, 0] * s + ox, oy - q[:, 1] * s, q[:, 2]]


def _raster_face(loops, depth, fidx, index) -> None:
    """Fill one projected planar face into the depth and face-index buffers."""
    h, w = depth.shape
    outer = loops[0]
    lo, hi = np.floor(outer[:, :2].min(axis=0)), np.ceil(outer[:, :2].max(axis=0))
    x0, y0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
    x1, y1 = min(int(hi[0]) + 1, w), min(int(hi[1]) + 1, h)
    if x1 <= x0 or y1 <= y0:
        return
    a = np.c_[outer[:, 0], outer[:, 1], np.ones(len(outer))]
    coef = np.linalg.lstsq(a, outer[:, 2], rcond=None)[0]
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    polys = [np.round((lp[:, :2] - [x0, y0]) * 16).astype(np.int32) for lp in loops]
    cv2.fillPoly(mask, polys, 1, lineType=cv2.LINE_8, shift=4)
    iy, ix = np.nonzero(mask)
    if len(iy) == 0:
        return
    gy, gx = iy + y0, ix + x0
    key = coef[0] * (gx + 0.5) + coef[1] * (gy + 0.5) + coef[2]
    key = np.clip(key, outer[:, 2].min(), outer[:, 2].max()).astype(np.float32)
    near = key < depth[gy, gx]
    depth[gy[near], gx[near]] = key[near]
    fidx[gy[near], gx[near]] = index


def rasterize(parts: list, cam: Camera, tf: tuple, size: tuple):
    """Depth-tested face indices for the parts; returns (fidx, face list, face part index)."""
    w, h = size
    depth = np.full((h, w), np.inf, np.float32)
    fidx = np.full((h, w), -1, np.int32)
    faces, owner = [], []
    for pi, part in enumerate(parts):
        for f in part.faces:
            if not cam.facing(f.normal, f.loops[0].mean(axis=0)):
                continue
            loops = [to_px(cam, lp, tf) for lp in f.loops]
            _raster_face(loops, depth, fidx, len(faces))
            faces.append(f)
            owner.append(pi)
    return fidx, faces, np.array(owner + [-1], np.int32)


def _edges(fidx, faces, owner, crease: float) -> np.ndarray:
    """Pixels where the part, the group or the surface direction changes."""
    normals = np.array([f.normal for f in faces] + [[0.0, 0.0, 0.0]])
    gid = np.array([o * 1000 + f.group for o, f in zip(owner[:-1], faces, strict=True)] + [-1])
    edge = np.zeros(fidx.shape, bool)
    for a, b in ((fidx[:, 1:], fidx[:, :-1]), (fidx[1:, :], fidx[:-1, :])):
        diff = a != b
        ga, gb = gid[a[diff]], gid[b[diff]]
        dots = np.einsum("ij,ij->i", normals[a[diff]], normals[b[diff]])
        hit = np.zeros(a.shape, bool)
        hit[diff] = (ga != gb) | (dots < crease)
        if a.shape[1] < fidx.shape[1]:
            edge[:, 1:] |= hit
        else:
            edge[1:, :] |= hit
    return edge


def _shade(faces, owner, cam: Camera, mode: str) -> np.ndarray:
    """Per-face RGB (0-255) for the shading mode: 'flat', 'lambert' or a fixed fill colour."""
    # Light is scaled per part so that the best-lit of its large faces shows its true colour.
    normals = np.array([cam.view @ f.normal for f in faces]).reshape(-1, 3)
    lam = np.clip(normals @ LIGHT, 0.0, 1.0)
    area = np.array([np.linalg.norm(np.cross(f.loops[0] - f.loops[0][0],
                                             np.roll(f.loops[0], -1, 0) - f.loops[0][0]).sum(0))
                     for f in faces])
    n = int(owner.max()) + 1 if len(owner) else 1
    biggest, best = np.zeros(n), np.zeros(n)
    np.maximum.at(biggest, owner, area)
    big = area >= 0.25 * biggest[owner]
    np.maximum.at(best, owner[big], lam[big])
    lam = lam / np.maximum(best[owner], 0.35)
    half = (LIGHT + [0, 0, 1.0]) / np.linalg.norm(LIGHT + [0, 0, 1.0])
    out = []
    for f, n, b in zip(faces, normals, lam, strict=True):
        if mode == "flat":
            out.append(f.rgb * (0.74 + 0.26 * round(b * 3) / 3))
        elif mode == "lambert":
            spec = 0.16 * max(0.0, float(np.dot(n, half))) ** 24
            out.append(f.rgb * (0.52 + 0.48 * b) + 255 * spec)
        else:
            out.append(np.asarray(mode, float) * (0.97 + 0.03 * b))
    out.append([0, 0, 0])
    return np.clip(np.array(out), 0, 255).astype(np.uint8)


@dataclass
class Image3D:
    """A rendered model: colour, coverage, visible part map and each part's own silhouette area."""

    rgb: np.ndarray
    alpha: np.ndarray
    part: np.ndarray
    solo: np.ndarray


def render(parts, cam, tf, size, shading="lambert", line=2.0, line_rgb=(20, 20, 20),
           crease=0.8, ss=2) -> Image3D:
    """Render parts into a (w, h) image with ss-times supersampling."""
    w, h = size
    tf_ss = (tf[0] * ss, tf[1] * ss, tf[2] * ss)
    fidx, faces, owner = rasterize(parts, cam, tf_ss, (w * ss, h * ss))
    rgb = _shade(faces, owner[:-1], cam, shading)[fidx]
    cover = fidx >= 0
    if line > 0 and faces:
        edge = _edges(fidx, faces, owner, crease)
        k = max(1, int(round(line * ss)))
        edge = cv2.dilate(edge.astype(np.uint8), cv2.getStructuringElement(
            cv2.MORPH_ELLIPSE, (k, k))) > 0
        rgb[edge] = line_rgb
        cover = cover | edge
    rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
    alpha = cv2.resize(cover.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
    part = owner[fidx[ss // 2::ss, ss // 2::ss]][:h, :w]
    solo = np.array([_solo_area(p, cam, tf, (w, h)) for p in parts])
    return Image3D(rgb, alpha, part, solo)


def _solo_area(part, cam, tf, size) -> int:
    """Pixels the part would cover if nothing hid it."""
    w, h = size
    mask = np.zeros((h, w), np.uint8)
    for f in part.faces:
        if cam.facing(f.normal, f.loops[0].mean(axis=0)):
            pts = to_px(cam, f.loops[0], tf)[:, :2]
            cv2.fillPoly(mask, [np.round(pts * 4).astype(np.int32)], 1, shift=2)
    return int(mask.sum())


def visible_share(img: Image3D) -> np.ndarray:
    """Share of each part's own silhouette that is visible in the render."""
    counts = np.bincount(img.part[img.part >= 0].ravel(), minlength=len(img.solo))
    return counts / np.maximum(img.solo, 1)
