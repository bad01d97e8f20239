"""The RGB-D camera: a fixed pinhole view rendered by TinyRenderer, depth made metric, and
optionally a sensor model (app.sim.sensor) between the render and the frame."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as p

from app.pipeline.cell import Frame
from app.sim.backdrop import Backdrop
from app.sim.sensor import Sensor


@dataclass(frozen=True)
class CameraSpec:
    """Camera pose (eye, target, up in the world) and optics."""

    # In front of the product (the robot is behind it), 1 m up, looking down ~31 degrees. The
    # oblique view of the marker is what makes PnP's rotation well conditioned: seen nearly
    # square-on (as from straight above the product), a 0.1 m marker at 1 m leaves its tilt
    # uncertain by a degree or more, i.e. 1-2 cm at the product, and by 5-10 degrees with plain
    # ArUco corners; from here solvePnP (sub-pixel corners) is good to ~3 mm at the product.
    # fov 45 rather than 60 gives the marker ~52 px. Every placement of the paper's grid,
    # raised 0.2 m and yawed +-0.5 rad, stays >= 60 px inside the image and never hides the
    # marker; the arm at home is behind the product, so it occludes nothing. The price of the
    # oblique view: side faces show, e.g. a strip of the cell under the lid's 2 cm overhang.
    eye: tuple[float, float, float] = (0.0, -1.1, 1.0)
    target: tuple[float, float, float] = (0.0, -0.5, 0.0)
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)  # image up = world +y (towards the robot)
    width: int = 640
    height: int = 480
    fov_deg: float = 45.0  # vertical
    near: float = 0.05
    far: float = 4.0
    # Render n times larger and average n x n blocks (anti-aliasing). Off by default: it costs
    # 3-4x the render time and did not reliably improve marker corners in our measurements.
    supersample: int = 1



class Camera:
    """Renders frames from a CameraSpec in one pybullet client.

    `pose_error` (a shift in metres, a rotation vector in radians) puts the camera off its
    nominal pose, as a real mount is; `sensor` adds light, colour and depth effects. Neither
    is told to the pipeline, which finds the camera's pose from the marker.
    """

    def __init__(self, cid: int, spec: CameraSpec | None = None, *, sensor: Sensor | None = None,
                 pose_error: tuple[np.ndarray, np.ndarray] | None = None):
        self.cid = cid
        self.spec = spec or CameraSpec()
        self.sensor = sensor
        self.backdrop: Backdrop | None = None  # the table, drawn once (app.sim.backdrop)
        self.renders = 0  # frames rendered so far: the sensor's noise stream per frame
        s = self.spec
        self.eye = np.asarray(s.eye, float)
        if pose_error is None:
            self.view = p.computeViewMatrix(s.eye, s.target, s.up, physicsClientId=cid)
        else:
            shift, rotvec = pose_error
            rot = cv2.Rodrigues(np.asarray(rotvec, float).reshape(3, 1))[0]
            self.eye = self.eye + np.asarray(shift, float)
            forward = rot @ np.subtract(s.target, s.eye)
            self.view = p.computeViewMatrix(self.eye.tolist(), (self.eye + forward).tolist(),
                                            (rot @ np.asarray(s.up, float)).tolist(),
                                            physicsClientId=cid)
        self.proj = p.computeProjectionMatrixFOV(s.fov_deg, s.width / s.height, s.near, s.far,
                                                 physicsClientId=cid)

    def _light(self) -> dict:
        """getCameraImage's light arguments: passed only when they differ from the renderer's
        default, since TinyRenderer keeps the last light a client was given."""
        return self.sensor.light if self.sensor is not None and self.sensor.light else {}

    def _seen_as(self) -> tuple:
        """What decides how this camera sees a still body: its pose, optics and light."""
        s = self.spec
        return (tuple(self.view), tuple(self.proj), s.width, s.height, s.supersample,
                tuple(sorted((k, str(v)) for k, v in self._light().items())))

    def _grab(self, cid: int) -> tuple[np.ndarray, np.ndarray]:
        """What this camera's view shows in client `cid`: colour (uint8) and z-buffer."""
        s, n = self.spec, self.spec.supersample
        w, h = s.width * n, s.height * n
        _, _, rgba, zbuf, _ = p.getCameraImage(
            w, h, self.view, self.proj, renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=cid, **self._light())
        return (np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3],
                np.asarray(zbuf, dtype=np.float32).reshape(h, w))

    def intrinsics(self) -> np.ndarray:
        """K from the projection matrix; v points down the image."""
        s, n = self.spec, self.spec.supersample
        proj = np.asarray(self.proj).reshape(4, 4).T  # pybullet gives column-major
        fx = proj[0, 0] * s.width / 2
        fy = proj[1, 1] * s.height / 2
        # TinyRenderer puts the optical axis on column W/2 but one row above H/2 (it flips rows
        # as H-1-y); averaging n x n blocks then shifts both by (n-1)/2 fine pixels. Measured
        # to 0.01 px with point targets: n=1 (0, -1), n=2 (-0.25, -0.75), n=3 (-0.33, -0.67).
        cx = s.width / 2 - (n - 1) / (2 * n)
        cy = s.height / 2 - (n + 1) / (2 * n)
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera rotation (OpenCV axes: x right, y down, z forward) and position in the world."""
        view = np.asarray(self.view).reshape(4, 4).T
        r_gl = view[:3, :3].T  # OpenGL camera axes: x right, y up, z backwards
        return r_gl @ np.diag([1.0, -1.0, -1.0]), self.eye.copy()

    def project(self, point: tuple[float, float, float]) -> tuple[float, float] | None:
        """The pixel (u, v) a world point is seen at, or None behind the camera."""
        rot, eye = self.pose()
        cam = rot.T @ (np.asarray(point, float) - eye)
        if cam[2] <= 1e-6:
            return None
        uvw = self.intrinsics() @ cam
        return float(uvw[0] / uvw[2]), float(uvw[1] / uvw[2])

    def render(self) -> Frame:
        """One RGB-D frame: uint8 colour, float32 metric depth along the optical axis."""
        s, n = self.spec, self.spec.supersample
        if self.backdrop is not None and not self._light().get("shadow"):
            rgb, zbuf = self.backdrop.under(self._seen_as(), self._grab)
        else:  # a shadow falls on the table, which then differs from frame to frame
            rgb, zbuf = self._grab(self.cid)
        zbuf = zbuf.astype(np.float64)
        # Invert the OpenGL perspective depth mapping to distance along the optical axis.
        depth = s.far * s.near / (s.far - (s.far - s.near) * zbuf)
        depth[zbuf >= 1.0] = math.inf
        if n > 1:
            rgb = cv2.resize(rgb, (s.width, s.height), interpolation=cv2.INTER_AREA)
            # Depth is not averaged (that would invent surfaces at edges): the nearest of the
            # block's samples, like a real sensor's first return.
            depth = depth.reshape(s.height, n, s.width, n).min(axis=(1, 3))
        depth = depth.astype(np.float32)
        if self.sensor is not None:
            rgb, depth = self.sensor.apply(rgb, depth, self.renders)
        self.renders += 1
        return Frame(rgb=np.ascontiguousarray(rgb), depth=depth, K=self.intrinsics())
