"""The ArUco marker: a textured square flat on the table, its image made by OpenCV at run time."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cv2
import pybullet as p

MARKER_DICTIONARY = "DICT_4X4_50"
MARKER_ID = 0
MARKER_LENGTH = 0.10  # side of the black square, metres
BORDER_LENGTH = 0.14  # side of the white square around it
_MARKER_PX = 360  # 6 bits (4 data + 2 border) of 60 pixels each
_LIFT = 0.0005  # above the table top, so the square never z-fights with it
# TinyRenderer interpolates UVs affinely in screen space, which shifts texture edges by pixels on
# a large oblique triangle; a fine grid of small triangles keeps the marker's corners where
# they belong (needed for a PnP good to a few millimetres).
_GRID = 28  # cells per side: 0.14 m / 28 = 5 mm

CACHE_DIR = Path(tempfile.gettempdir()) / "actflex-sim"


def _grid_obj(side: float, cells: int) -> str:
    """A square of side metres in the xy plane facing +z, as cells x cells quads with UVs.

    UVs follow the OBJ convention (v up, image row 0 at v = 1), so the image appears upright
    seen from above with world +y up: image right = +x, image up = +y. OpenCV's marker frame is
    then x = world +x, y = world +y, z = up (checked by detection in tests/sim).
    """
    lines = [f"# ArUco marker, {side} m square, {cells}x{cells} cells"]
    n = cells + 1
    for j in range(n):
        for i in range(n):
            lines.append(f"v {side * (i / cells - 0.5):.6f} {side * (j / cells - 0.5):.6f} 0")
    for j in range(n):
        for i in range(n):
            lines.append(f"vt {i / cells:.6f} {j / cells:.6f}")
    lines.append("vn 0 0 1")
    for j in range(cells):
        for i in range(cells):
            a, b = j * n + i + 1, j * n + i + 2
            c, d = a + n, b + n
            lines.append(f"f {a}/{a}/1 {b}/{b}/1 {d}/{d}/1")
            lines.append(f"f {a}/{a}/1 {d}/{d}/1 {c}/{c}/1")
    return "\n".join(lines) + "\n"


def _write_atomic(path: Path, data: bytes) -> None:
    """Write a file so that a concurrent reader (another worker) never sees it half written."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def marker_files(cache_dir: Path = CACHE_DIR) -> tuple[Path, Path]:
    """The marker texture PNG and mesh OBJ, generated once per machine."""
    cache_dir.mkdir(parents=True, exist_ok=True)
    png = cache_dir / f"aruco_{MARKER_DICTIONARY}_{MARKER_ID}.png"
    obj = cache_dir / f"aruco_square_{BORDER_LENGTH:.3f}_{_GRID}.obj"
    if not png.is_file():
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, MARKER_DICTIONARY))
        img = cv2.aruco.generateImageMarker(dictionary, MARKER_ID, _MARKER_PX, borderBits=1)
        pad = round(_MARKER_PX * (BORDER_LENGTH / MARKER_LENGTH - 1) / 2)
        img = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
        ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
        assert ok, "PNG encoding of the marker failed"
        _write_atomic(png, buf.tobytes())
    if not obj.is_file():
        _write_atomic(obj, _grid_obj(BORDER_LENGTH, _GRID).encode())
    return png, obj


def add_marker(cid: int, xy: tuple[float, float], yaw: float = 0.0) -> int:
    """A visual-only marker body lying on the table, centred at xy, rotated by yaw about z."""
    png, obj = marker_files()
    vis = p.createVisualShape(p.GEOM_MESH, fileName=str(obj), physicsClientId=cid)
    quat = p.getQuaternionFromEuler((0.0, 0.0, yaw))
    body = p.createMultiBody(0.0, -1, vis, basePosition=(xy[0], xy[1], _LIFT),
                             baseOrientation=quat, physicsClientId=cid)
    texture = p.loadTexture(str(png), physicsClientId=cid)
    p.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=(1, 1, 1, 1),
                        physicsClientId=cid)
    return body
