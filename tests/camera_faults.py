"""Camera faults for perception tests: what a real RGB-D camera does to a clean render.

Tests and the offline probe (`python tests/camera_faults.py`) build frames of the pybullet cell
and spoil them here: the light (direction, intensity, colour, shadows) by re-rendering; the
colour sensor (read and shot noise, exposure, white balance, black level, blur, vignetting, a
light gradient, JPEG) and the depth sensor (noise growing with distance, missing pixels at
edges and at random, quantisation) on the arrays; and distractor boxes on the table. Ground
truth is read here only to score; the perception code under test gets the frame alone.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import pybullet as p

if __name__ == "__main__":  # run as a script from the repository root
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.pipeline.cell import Frame
from app.sim.cell import SimCell
from app.sim.world import add_box
from app.vision.colors import COLOR_RGB


@dataclass(frozen=True)
class Light:
    """A directional light for TinyRenderer; None fields keep pybullet's defaults."""

    direction: tuple[float, float, float] | None = None
    color: tuple[float, float, float] | None = None
    ambient: float | None = None
    diffuse: float | None = None
    specular: float | None = None
    shadow: bool = False


@dataclass(frozen=True)
class Faults:
    """One camera's faults; the defaults change nothing."""

    light: Light = field(default_factory=Light)
    read_noise: float = 0.0  # grey levels (sigma)
    shot_noise: float = 0.0  # variance per grey level of signal
    exposure: float = 1.0
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)  # per-channel gain (R, G, B)
    black_level: float = 0.0  # grey levels added everywhere (a lifted black)
    blur: float = 0.0  # Gaussian sigma, px
    vignetting: float = 0.0  # brightness lost at the image corners (fraction)
    gradient: float = 0.0  # brightness change from one side of the image to the other
    gradient_angle: float = 0.0  # direction of the gradient in the image (rad)
    jpeg: int | None = None  # JPEG quality; None: no compression
    depth_noise: float = 0.0  # sigma (m) at 1 m; grows with the square of the distance
    depth_edge_missing: float = 0.0  # share of the pixels at depth edges with no value
    depth_missing: float = 0.0  # share of all pixels with no value
    depth_step: float = 0.0  # quantisation (m)
    missing_value: float = math.inf  # what a pixel without depth holds (inf, 0 or nan)


NONE = Faults()


def sample(level: str, seed: int) -> Faults:
    """Faults drawn for a level (mild, realistic, harsh) from a seed; `none` changes nothing."""
    if level == "none":
        return NONE
    k = {"mild": 0.35, "realistic": 0.7, "harsh": 1.0}[level]
    rng = np.random.default_rng(seed)

    def u(lo: float, hi: float) -> float:
        return float(rng.uniform(lo, hi))

    azimuth, elevation = u(0, 2 * math.pi), u(math.radians(35), math.radians(80))
    warm = u(-0.25, 0.25) * k  # colour temperature: warm light reds, cool light blues
    light = Light(direction=(math.cos(azimuth) * math.cos(elevation),
                             math.sin(azimuth) * math.cos(elevation), math.sin(elevation)),
                  color=(1.0 + warm, 1.0, 1.0 - warm), ambient=u(0.5, 0.7),
                  diffuse=u(0.35, 0.55), specular=u(0.0, 0.2) * k, shadow=level != "mild")
    wb = np.exp(rng.normal(0.0, 0.12 * k, 3))
    return Faults(
        light=light, read_noise=u(1, 9) * k, shot_noise=u(0.0, 0.15) * k,
        exposure=float(np.exp(u(-0.6, 0.35) * k)), white_balance=tuple(wb / wb[1]),
        black_level=u(0, 12) * k, blur=u(0.0, 1.4) * k, vignetting=u(0.0, 0.35) * k,
        gradient=u(0.0, 0.45) * k, gradient_angle=u(0, 2 * math.pi),
        jpeg=int(round(95 - u(0, 35) * k)), depth_noise=u(0.5, 3.0) * k / 1000,
        depth_edge_missing=u(0.2, 0.8) * k, depth_missing=u(0.0, 0.03) * k,
        depth_step=[0.0005, 0.001, 0.002][int(rng.integers(0, 3))] if k > 0.5 else 0.0005,
        missing_value=[math.inf, 0.0, math.nan][int(rng.integers(0, 3))])


def render(cell: SimCell, light: Light = Light(), view: str = "work") -> Frame:
    """A frame of the cell's work (or deposit) camera under a light (bypasses the cell's
    frame cache)."""
    cam = cell.camera if view == "work" else cell.deposit_camera
    if light == Light():
        return cam.render()
    s = cam.spec
    kw: dict = {"shadow": int(light.shadow)}
    for key, name in (("lightDirection", "direction"), ("lightColor", "color"),
                      ("lightAmbientCoeff", "ambient"), ("lightDiffuseCoeff", "diffuse"),
                      ("lightSpecularCoeff", "specular")):
        if getattr(light, name) is not None:
            kw[key] = getattr(light, name)
    _, _, rgba, zbuf, _ = p.getCameraImage(s.width, s.height, cam.view, cam.proj,
                                           renderer=p.ER_TINY_RENDERER,
                                           flags=p.ER_NO_SEGMENTATION_MASK,
                                           physicsClientId=cell.cid, **kw)
    rgb = np.asarray(rgba, np.uint8).reshape(s.height, s.width, 4)[..., :3]
    zbuf = np.asarray(zbuf, np.float64).reshape(s.height, s.width)
    depth = s.far * s.near / (s.far - (s.far - s.near) * zbuf)
    depth[zbuf >= 1.0] = math.inf
    return Frame(rgb=np.ascontiguousarray(rgb), depth=depth.astype(np.float32),
                 K=cam.intrinsics())


def spoil_rgb(rgb: np.ndarray, f: Faults, rng: np.random.Generator) -> np.ndarray:
    """The colour sensor's faults on a clean image."""
    h, w = rgb.shape[:2]
    x = rgb.astype(np.float32)
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    gain = np.ones((h, w), np.float32)
    if f.vignetting:
        r2 = ((u - w / 2) ** 2 + (v - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
        gain *= 1.0 - f.vignetting * r2
    if f.gradient:
        s = ((u - w / 2) * math.cos(f.gradient_angle) + (v - h / 2) * math.sin(f.gradient_angle))
        gain *= 1.0 + f.gradient * s / max(float(np.abs(s).max()), 1.0)
    x *= (gain * f.exposure)[..., None] * np.asarray(f.white_balance, np.float32)
    if f.blur:
        x = cv2.GaussianBlur(x, (0, 0), f.blur)
    sigma = np.sqrt(f.read_noise ** 2 + f.shot_noise * np.clip(x, 0, None))
    x = x + sigma * rng.standard_normal(x.shape).astype(np.float32) + f.black_level
    out = np.clip(np.round(x), 0, 255).astype(np.uint8)
    if f.jpeg is not None:
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, int(f.jpeg)])
        assert ok
        out = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return np.ascontiguousarray(out)


def spoil_depth(depth: np.ndarray, f: Faults, rng: np.random.Generator) -> np.ndarray:
    """The depth sensor's faults on exact metric depth."""
    z = depth.astype(np.float64).copy()
    seen = np.isfinite(z)
    if f.depth_noise:
        z[seen] += rng.standard_normal(int(seen.sum())) * f.depth_noise * z[seen] ** 2
    if f.depth_step:
        z[seen] = np.round(z[seen] / f.depth_step) * f.depth_step
    lost = np.zeros(z.shape, bool)
    if f.depth_edge_missing:
        zz = np.where(seen, depth, 10.0).astype(np.float32)
        jump = cv2.morphologyEx(zz, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0.01
        jump = cv2.dilate(jump.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        lost |= jump & (rng.random(z.shape) < f.depth_edge_missing)
    if f.depth_missing:
        lost |= rng.random(z.shape) < f.depth_missing
    z[lost | ~seen] = math.inf
    z[lost] = f.missing_value
    return z.astype(np.float32)


def spoil(frame: Frame, f: Faults, seed: int) -> Frame:
    """A copy of a clean frame with the sensor's faults (the light is the render's business)."""
    rng = np.random.default_rng(seed + 7919)
    return replace(frame, rgb=spoil_rgb(frame.rgb, f, rng), depth=spoil_depth(frame.depth, f, rng))


def capture(cell: SimCell, f: Faults, seed: int) -> Frame:
    """Render under the faults' light, then spoil with the sensor's faults."""
    return spoil(render(cell, f.light), f, seed)


def product_xy(cell: SimCell) -> tuple[float, float, float]:
    """Where the product's frame stands in the world (x, y) and its yaw (ground truth)."""
    ox, oy, _ = cell.product_origin()
    pl = cell.placement
    return ox + pl.x, oy + pl.y, pl.yaw


def add_distractor(cell: SimCell, color: str, offset: tuple[float, float],
                   size: tuple[float, float, float] = (0.06, 0.06, 0.04)) -> int:
    """A static box of a named colour on the table, `offset` (m) from the product's centre."""
    x, y, _ = product_xy(cell)
    half = tuple(s / 2 for s in size)
    return add_box(cell.cid, half, (x + offset[0], y + offset[1], size[2] / 2), COLOR_RGB[color])


def remove_part(cell: SimCell, part_id: str) -> None:
    """Take a part out of the scene, as a finished step would (the rest stays as it is)."""
    p.removeBody(cell.scene.parts.pop(part_id), physicsClientId=cell.cid)


def top_centre_base(cell: SimCell, part_id: str) -> np.ndarray:
    """Ground truth: the centre of a part's top face in the robot base frame, z above the table."""
    pos, quat = p.getBasePositionAndOrientation(cell.scene.parts[part_id],
                                                physicsClientId=cell.cid)
    rot = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    top = np.asarray(pos) + rot @ np.array([0.0, 0.0, cell.product.part(part_id).size[2] / 2])
    base = cell.template.to_base(top)
    return np.array([base[0], base[1], top[2]])


def perceive(frame: Frame, info, target: dict) -> tuple[np.ndarray | None, str | None]:
    """What a step of the loop makes of a frame with the symbolic models: the perceived point
    in the base frame, or None and why not (the loop's own functions, in its order)."""
    from app.errors import ActFlexError
    from app.llm.images import Prepared
    from app.llm.symbolic.matching import match
    from app.llm.symbolic.perception import locate
    from app.pipeline.geometry import pixel_to_base
    from app.pipeline.keypoint_check import KeypointCheck
    from app.pipeline.schemas import Keypoint
    from app.pipeline.sensing import prepare

    try:
        sensed = prepare(frame, info)
        rgb, heights = sensed.frame.rgb, sensed.heights
        if match(rgb, [target], heights=heights)["missing"]:
            return None, "matching: missing"
        kp = locate(rgb, target, heights=heights)
        check = KeypointCheck(rgb=rgb, heights=heights, color=target.get("color"),
                              name=target["name"], marker=sensed.marker)
        h, w = rgb.shape[:2]
        problem = check(Keypoint(**kp), Prepared(images=[], sent_size=(w, h),
                                                 original_size=(w, h)))
        if problem is not None:
            return None, f"check: {problem}"
        assert check.refined is not None
        return np.array(pixel_to_base(*check.refined, sensed.frame, info, sensed.pose)), None
    except ActFlexError as exc:
        return None, f"{type(exc).__name__}: {exc}"


def steps_errors(cell: SimCell, shoot, distractors: list[tuple[str, tuple[float, float],
                                                              tuple[float, float, float]]] = ()
                 ) -> list[dict]:
    """Perceive every part of the product in removal order, taking each away after its step;
    per step the error (mm) to the nearest part of the target's colour still there.
    `shoot(cell, k)` gives the frame of step k."""
    info = cell.describe()
    for color, offset, size in distractors:
        add_distractor(cell, color, offset, size)
    out = []
    for k, planned in enumerate(cell.product.removal_order()):
        spec = cell.product.part(planned)
        same = [q.id for q in cell.product.parts
                if q.rests_on and q.color == spec.color and q.id in cell.scene.parts]
        target = {"name": spec.name, "color": spec.color, "type": spec.type}
        got, why = perceive(shoot(cell, k), info, target)
        truths = {q: top_centre_base(cell, q) for q in same}
        pid = planned if planned in truths else same[0]
        if got is not None:
            pid = min(truths, key=lambda q: float(np.linalg.norm(truths[q] - got)))
        err = float(np.linalg.norm(truths[pid] - got)) * 1000 if got is not None else math.inf
        out.append({"part": pid, "error_mm": err, "why": why, "point": got})
        remove_part(cell, pid)
    return out


def distractors(cell: SimCell, rng: np.random.Generator, occluder: bool = False
                ) -> list[tuple[str, tuple[float, float], tuple[float, float, float]]]:
    """A carton of a removable part's colour beside the product, and a tall box hiding a front
    corner of it if asked (offsets from the product's centre, in the world)."""
    colours = sorted({q.color for q in cell.product.parts if q.rests_on})
    half = max(q.size[0] for q in cell.product.parts) / 2
    x, y, _ = product_xy(cell)
    marker = cell._marker_xy()
    while True:  # clear of the marker, which the camera must see
        side = float(rng.choice([-1.0, 1.0]))
        offset = (side * (half + rng.uniform(0.15, 0.3)), float(rng.uniform(-0.15, 0.1)))
        if math.dist((x + offset[0], y + offset[1]), marker) > 0.22:
            break
    out = [(colours[int(rng.integers(len(colours)))], offset, (0.12, 0.08, 0.06))]
    if occluder:
        depth = max(q.size[1] for q in cell.product.parts) / 2
        top = max(q.position[2] + q.size[2] / 2 for q in cell.product.parts)
        out.append(("red", (-side * half * rng.uniform(0.45, 0.75), -(depth + 0.04)),
                    (0.06, 0.06, top + (cell.placement.z or 0.0) + 0.05)))
    return out


SHOW_MM = 15.0  # steps off by more than this are listed
PROBE_PLACEMENTS = [None, {"x": 0.1, "y": -0.1, "z": 0.2}, {"x": -0.1, "y": 0.0, "z": 0.1}]


def probe(level: str, products: list[str], seeds: range, robot: str = "panda",
          placements: list = PROBE_PLACEMENTS, *, source: str = "realism",
          distract: bool = False, occlude: bool = False, show: bool = True) -> np.ndarray:
    """Perception error over products x placements x seeds at a level; prints the misses.

    `source` "realism": the cell's own randomisation (app.sim.realism, its clutter included);
    "faults": a clean cell spoiled here (`sample`), with `distract`/`occlude` boxes."""
    from app.sim.products import PRODUCTS
    from app.sim.robot import load_template

    template = load_template(robot)
    errors = []
    for name in products:
        for placement in placements:
            for seed in seeds:
                extra: list = []
                if source == "realism":
                    cell = SimCell(PRODUCTS[name], template, placement,
                                   realism={"level": level, "seed": seed})

                    def shoot(c: SimCell, k: int) -> Frame:
                        return c.camera.render()
                else:
                    cell = SimCell(PRODUCTS[name], template, placement)
                    faults = sample(level, seed)
                    if distract or occlude:
                        extra = distractors(cell, np.random.default_rng(seed + 5000), occlude)

                    def shoot(c: SimCell, k: int, f: Faults = faults, s: int = seed) -> Frame:
                        return capture(c, f, s * 101 + k)
                try:
                    rows = steps_errors(cell, shoot, extra)
                finally:
                    cell.close()
                for r in rows:
                    errors.append(r["error_mm"])
                    if show and r["error_mm"] > SHOW_MM:
                        print(f"  {name} {placement} seed {seed} {r['part']}: "
                              f"{r['error_mm']:.0f} mm {r['why'] or ''}"[:220])
    a = np.asarray(errors)
    lost = int(np.sum(~np.isfinite(a)))
    extras = (" +distractor" if distract else "") + (" +occluder" if occlude else "")
    print(f"{source} {level} {robot} {','.join(products)} seeds {seeds.start}-{seeds.stop - 1}"
          f"{extras}: {len(a)} steps, lost {lost}, median {np.median(a):.1f} mm, "
          f"p95 {np.percentile(a, 95):.1f} mm, max {np.max(a):.1f} mm, "
          f"over 15 mm {np.mean(a > 15):.1%}")
    return a


def probe_verification(level: str, products: list[str], seeds: range, robot: str = "panda"
                       ) -> tuple[int, int]:
    """Verification against the randomised cell's deposit camera: each part of each product
    dropped into the tray must count as arrived, and a second frame of an unchanged tray (new
    noise only) must not. Returns (wrong verdicts, parts); prints the wrong ones."""
    from app.pipeline.sensing import prepare
    from app.pipeline.verify import verify
    from app.sim.products import PRODUCTS
    from app.sim.robot import load_template

    template, wrong, parts = load_template(robot), 0, 0
    for name in products:
        for seed in seeds:
            cell = SimCell(PRODUCTS[name], template, realism={"level": level, "seed": seed})
            try:
                work = prepare(cell.camera.render(), cell.describe())
                dx, dy, _ = cell.deposit_world
                for k, pid in enumerate(cell.product.removal_order()):
                    color = cell.product.part(pid).color
                    before, still = cell.deposit_camera.render(), cell.deposit_camera.render()
                    p.resetBasePositionAndOrientation(
                        cell.scene.parts[pid], (dx + 0.04 * (k % 3 - 1), dy + 0.03 * (k % 2),
                                                0.1 + 0.05 * k), (0, 0, 0, 1),
                        physicsClientId=cell.cid)
                    for _ in range(240):  # let it fall and settle in the tray
                        p.stepSimulation(physicsClientId=cell.cid)
                    after = cell.deposit_camera.render()
                    args = ((320.0, 200.0), color, work.frame, work.frame, before)
                    same = verify(*args, still, table_rgb=work.table_rgb)
                    came = verify(*args, after, table_rgb=work.table_rgb)
                    parts += 1
                    if same.arrived or not came.arrived:
                        wrong += 1
                        print(f"  {name} seed {seed} {pid}: unchanged tray {same.new_pixels} px,"
                              f" after the drop {came.new_pixels} px")
            finally:
                cell.close()
    print(f"verification {level} {robot} {','.join(products)} seeds {seeds.start}-"
          f"{seeds.stop - 1}: {wrong} wrong verdicts of {2 * parts} ({parts} parts)")
    return wrong, parts


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("level")
    ap.add_argument("--verification", action="store_true",
                    help="probe verification (deposit view) instead of perception")
    ap.add_argument("--products", default="SB,DB")
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--source", choices=["realism", "faults"], default="realism")
    ap.add_argument("--distract", action="store_true", help="a carton of a target's colour")
    ap.add_argument("--occlude", action="store_true", help="and a tall box in front")
    args = ap.parse_args()
    lo, hi = (int(x) for x in args.seeds.split("-"))
    if args.verification:
        probe_verification(args.level, args.products.split(","), range(lo, hi + 1), args.robot)
    else:
        probe(args.level, args.products.split(","), range(lo, hi + 1), args.robot,
              source=args.source, distract=args.distract, occlude=args.occlude)
