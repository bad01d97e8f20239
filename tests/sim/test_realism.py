"""The randomised cell (scene_options.realism): every knob changes the frame or the depth the
way app/sim/realism.py's table says, seeded cells are identical, level none is unchanged, and a
realistic SB job runs end to end through the real worker.

Knobs are tested one at a time on level none with one override, so nothing else moves.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import pybullet as p
import pytest
from support import wait_for_job

from app.errors import BadInput
from app.jobs.intake import parse_scene_options
from app.pipeline.cell import Frame
from app.sim import realism as R
from app.sim.cell import SimCell
from app.sim.products import DB, SB
from app.sim.robot import load_template
from app.sim.scoring import score
from app.sim.world import footprint
from app.vision.colors import COLOR_RGB, HSV_RANGES
from app.viz.cell import layout

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
# Image patches of bare table in the nominal SB frame of the Panda's cell (rows, columns).
NEAR_TABLE = (slice(400, 470), slice(430, 600))  # bottom right: nearest the camera
FAR_TABLE = (slice(95, 150), slice(440, 600))  # top right: furthest
CORNER = (slice(0, 40), slice(0, 40))


@pytest.fixture(scope="module")
def panda():
    return load_template("panda")


@lru_cache(maxsize=32)
def _shot(knobs: tuple, level: str = "none", seed: int = 0) -> tuple[Frame, dict]:
    """The work frame of an SB cell on the Panda with these realism overrides, and a few facts
    about the cell (cached: a cell costs about a second)."""
    realism = {"level": level, "seed": seed, **dict(knobs)}
    cell = SimCell(SB, load_template("panda"), {}, realism=realism)
    try:
        frame = cell.sense()
        facts = {"sensor": cell.camera.sensor, "pose": cell.camera.pose(),
                 "info": cell.describe(), "clutter": list(cell.clutter),
                 "bodies": p.getNumBodies(physicsClientId=cell.cid)}
    finally:
        cell.close()
    return frame, facts


def shot(level: str = "none", seed: int = 0, **knobs) -> tuple[Frame, dict]:
    return _shot(tuple(sorted(knobs.items())), level, seed)


def nominal() -> Frame:
    return shot()[0]


def patch(img: np.ndarray, where: tuple[slice, slice]) -> np.ndarray:
    return img[where].astype(np.float64)


# --- the spec and its validation -----------------------------------------------------------

def test_every_knob_is_off_at_none_and_the_levels_grow():
    for name, knob in R.KNOBS.items():
        none, mild, realistic, harsh = knob.levels
        assert not none, name
        assert mild <= realistic <= harsh, name
        assert (knob.limit is None) == isinstance(harsh, bool), name
    assert {k.group for k in R.KNOBS.values()} == {"light", "colour", "depth", "camera", "table",
                                                   "parts", "clutter"}
    assert R.table_markdown().count("\n") == len(R.KNOBS) + 1


def test_intake_accepts_realism_and_says_what_is_wrong():
    got = parse_scene_options('{"realism": {"level": "harsh", "seed": 4, "read_noise": 2}}')
    assert got == {"realism": {"level": "harsh", "seed": 4, "read_noise": 2.0}}
    assert parse_scene_options('{"realism": {"level": "mild"}}')["realism"]["seed"] == 0
    bad = {'{"realism": {"level": "extreme"}}': "level must be one of none, mild, realistic",
           '{"realism": {"seed": 1}}': "level must be one of",
           '{"realism": "harsh"}': "is an object",
           '{"realism": {"level": "mild", "seed": -1}}': "seed must be an integer",
           '{"realism": {"level": "mild", "seed": 1.5}}': "seed must be an integer",
           '{"realism": {"level": "mild", "fog": 1}}': "unknown knobs ['fog']",
           '{"realism": {"level": "mild", "read_noise": "3"}}': "read_noise must be a number",
           '{"realism": {"level": "mild", "read_noise": 99}}': "from 0 to 30",
           '{"realism": {"level": "mild", "read_noise": true}}': "must be a number",
           '{"realism": {"level": "mild", "shadows": 1}}': "shadows must be true or false",
           '{"realsim": {"level": "mild"}}': "unknown keys ['realsim']; known: disturb, missing"}
    for raw, message in bad.items():
        with pytest.raises(BadInput, match=message.replace("[", r"\[").replace("]", r"\]")):
            parse_scene_options(raw)


# --- none, seeds ---------------------------------------------------------------------------

def test_level_none_is_the_cell_without_realism(panda):
    plain = SimCell(SB, panda, {})
    try:
        before = plain.sense(), plain.sense("deposit")
        count = p.getNumBodies(physicsClientId=plain.cid)
    finally:
        plain.close()
    frame, facts = shot(seed=9)
    assert frame.rgb.tobytes() == before[0].rgb.tobytes()
    assert frame.depth.tobytes() == before[0].depth.tobytes()
    assert facts["sensor"] is None and facts["clutter"] == [] and facts["bodies"] == count


def test_the_same_seed_gives_the_same_frames_and_another_seed_does_not(panda):
    def frames(seed: int) -> list[bytes]:
        cell = SimCell(DB, panda, {"x": 0.05}, realism={"level": "harsh", "seed": seed})
        try:
            out = []
            for view in ("work", "deposit"):
                f = cell.sense(view)
                out += [f.rgb.tobytes(), np.nan_to_num(f.depth, nan=-1.0).tobytes()]
            p.resetBasePositionAndOrientation(cell.scene.parts["lid"], (0.0, 0.7, 0.1),
                                              (0, 0, 0, 1), physicsClientId=cell.cid)
            f = cell.sense()  # a second frame: new noise, drawn from the seed as well
            out += [f.rgb.tobytes(), np.nan_to_num(f.depth, nan=-1.0).tobytes()]
            return out
        finally:
            cell.close()

    first = frames(5)
    assert frames(5) == first
    other = frames(6)
    assert all(a != b for a, b in zip(first, other, strict=True))


# --- light ---------------------------------------------------------------------------------

def test_light_intensity_and_colour_temperature_change_the_table():
    base = patch(nominal().rgb, NEAR_TABLE).mean(axis=(0, 1))
    brighter = [patch(shot(seed=s, light_intensity=0.5)[0].rgb, NEAR_TABLE).mean(axis=(0, 1))
                for s in range(3)]
    assert max(abs(b.mean() - base.mean()) for b in brighter) > 10
    warm = [patch(shot(seed=s, light_kelvin=3000)[0].rgb, NEAR_TABLE).mean(axis=(0, 1))
            for s in range(3)]
    ratios = [w[0] / w[2] - base[0] / base[2] for w in warm]
    assert max(abs(r) for r in ratios) > 0.05  # red against blue moves with the temperature


def test_the_light_direction_shades_the_faces_differently_and_shadows_fall():
    moved = shot(seed=1, light_direction_deg=60)[0].rgb
    assert np.abs(moved.astype(int) - nominal().rgb).mean() > 2
    lit = shot(seed=1, light_direction_deg=60)[0].rgb.astype(int)
    shaded = shot(seed=1, light_direction_deg=60, shadows=True)[0].rgb.astype(int)
    darker = (lit - shaded).sum(axis=2) > 30
    assert darker.sum() > 500  # the product and the arm cast shadows on the table
    assert (shaded - lit).max() <= 3  # and a shadow never brightens anything


def test_ambient_moved_to_diffuse_deepens_the_contrast():
    # The case's front face looks away from the light: it gets the ambient part only.
    front = (slice(272, 282), slice(260, 380))

    def dim_to_lit(frame: Frame) -> float:
        return patch(frame.rgb, front).mean() / patch(frame.rgb, NEAR_TABLE).mean()

    frame, facts = shot(seed=2, light_contrast=0.5)
    light = facts["sensor"].light
    assert light["lightAmbientCoeff"] < 0.6 - 0.1 and light["lightDiffuseCoeff"] > 0.35 + 0.1
    assert dim_to_lit(frame) < dim_to_lit(nominal()) - 0.05


# --- colour sensor -------------------------------------------------------------------------

def test_read_and_shot_noise_raise_the_std_of_a_flat_table_patch():
    clean = patch(nominal().rgb, NEAR_TABLE).std()
    read = patch(shot(read_noise=6)[0].rgb, NEAR_TABLE).std()
    assert read == pytest.approx(math.hypot(clean, 6), rel=0.1)
    shot_ = patch(shot(shot_noise=0.5)[0].rgb, NEAR_TABLE)
    expected = 0.5 * math.sqrt(patch(nominal().rgb, NEAR_TABLE).mean())
    assert shot_.std() == pytest.approx(math.hypot(clean, expected), rel=0.15)


def test_exposure_scales_the_mean_by_the_drawn_gain():
    frame, facts = shot(seed=3, exposure_stops=0.5)
    gain = facts["sensor"].gain
    assert abs(math.log2(gain)) > 0.05
    want = np.clip(patch(nominal().rgb, FAR_TABLE) * gain, 0, 255).mean()  # bright ones clip
    assert patch(frame.rgb, FAR_TABLE).mean() == pytest.approx(want, rel=0.01)


def test_white_balance_error_moves_red_and_blue_against_green():
    frame, facts = shot(seed=4, white_balance=0.3)
    want = facts["sensor"].white
    got = patch(frame.rgb, FAR_TABLE).mean(axis=(0, 1)) / patch(nominal().rgb,
                                                                FAR_TABLE).mean(axis=(0, 1))
    assert np.allclose(got / got[1], want / want[1], rtol=0.02)
    assert np.abs(want - 1).max() > 0.02


def test_blur_softens_the_marker_edges():
    def sharpness(frame: Frame) -> float:
        grey = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY)[340:440, 30:150]
        return float(cv2.Laplacian(grey, cv2.CV_64F).var())
    assert sharpness(shot(blur_px=1.5)[0]) < 0.5 * sharpness(nominal())


def test_vignetting_darkens_the_corners_not_the_centre():
    frame = shot(vignetting=0.4)[0]
    corner = patch(frame.rgb, CORNER).mean() / patch(nominal().rgb, CORNER).mean()
    centre = (slice(230, 250), slice(310, 330))
    middle = patch(frame.rgb, centre).mean() / patch(nominal().rgb, centre).mean()
    assert corner == pytest.approx(1 - 0.4 * 0.93, abs=0.04)  # the patch's mean radius
    assert middle > 0.99


def test_jpeg_compression_is_the_frame_encoded_at_that_quality():
    frame = shot(jpeg_loss=40)[0]
    ok, buf = cv2.imencode(".jpg", nominal().rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 60])
    assert ok
    assert np.array_equal(frame.rgb, cv2.imdecode(buf, cv2.IMREAD_COLOR)[:, :, ::-1])
    assert not np.array_equal(frame.rgb, nominal().rgb)


# --- depth ---------------------------------------------------------------------------------

def test_depth_noise_grows_with_the_square_of_the_distance():
    noisy, clean = shot(depth_noise_m=0.004)[0].depth, nominal().depth
    sigma, z = {}, {}
    for name, where in (("near", NEAR_TABLE), ("far", FAR_TABLE)):
        sigma[name] = float((noisy[where] - clean[where]).std())
        z[name] = float(clean[where].mean())
    assert z["far"] > 1.2 * z["near"]
    for name in sigma:
        assert sigma[name] == pytest.approx(0.004 * z[name] ** 2, rel=0.1)
    assert sigma["far"] > sigma["near"] * 1.3


def test_depth_is_quantised_in_steps_that_grow_with_distance():
    stepped, clean = shot(depth_step_m=0.004)[0].depth, nominal().depth
    for where in (NEAR_TABLE, FAR_TABLE):
        levels = 1.0 / (stepped[where].astype(np.float64) * 0.004)  # disparity in steps
        assert np.abs(levels - np.rint(levels)).max() < 0.01  # every value on a step
        step = 0.004 * clean[where] ** 2
        assert np.abs(stepped[where] - clean[where]).max() <= step.max() * 0.6
    assert len(np.unique(stepped[NEAR_TABLE])) < len(np.unique(clean[NEAR_TABLE])) / 3
    gaps = {name: np.diff(np.unique(stepped[where])).max()
            for name, where in (("near", NEAR_TABLE), ("far", FAR_TABLE))}
    assert gaps["far"] > 1.3 * gaps["near"]  # coarser further away


def test_depth_goes_missing_at_edges_and_at_random_but_never_inf():
    frame = shot(depth_edge_px=2, depth_edge_drop=1.0)[0]
    edges = R.depth_edges(nominal().depth, 2)
    missing = np.isnan(frame.depth)
    assert missing.sum() > 1000
    assert np.array_equal(missing, edges)  # all of the band and nothing else
    inner = (slice(200, 230), slice(280, 360))  # the lid's top face: far from any edge
    assert not missing[inner].any()
    random = np.isnan(shot(depth_dropout=0.05)[0].depth)
    assert random.mean() == pytest.approx(0.05, rel=0.1)
    assert np.isinf(frame.depth).sum() == np.isinf(nominal().depth).sum()


# --- camera pose ---------------------------------------------------------------------------

def _marker_corners(frame: Frame) -> np.ndarray:
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary).detectMarkers(frame.rgb)
    assert ids is not None and len(ids) == 1
    return corners[0].reshape(4, 2)


def test_a_camera_pose_error_moves_the_marker_but_is_not_told_to_the_pipeline():
    frame, facts = shot(seed=1, camera_shift_m=0.02, camera_tilt_deg=2.0)
    moved = np.linalg.norm(_marker_corners(frame) - _marker_corners(nominal()), axis=1)
    assert moved.min() > 2.0
    rot, eye = facts["pose"]
    rot0, eye0 = shot()[1]["pose"]
    assert 0.0 < np.linalg.norm(eye - eye0) <= 0.02 + 1e-9
    angle = math.degrees(math.acos(np.clip((np.trace(rot0.T @ rot) - 1) / 2, -1, 1)))
    assert 0.0 < angle <= 2.0 + 1e-6
    assert facts["info"] == shot()[1]["info"]  # the data sheet says nothing of the camera


# --- table and parts -----------------------------------------------------------------------

def test_table_tint_and_texture():
    tinted = shot(seed=2, table_tint=1.0)[0]
    base = patch(nominal().rgb, NEAR_TABLE)
    assert np.abs(patch(tinted.rgb, NEAR_TABLE).mean(axis=(0, 1))
                  - base.mean(axis=(0, 1))).max() > 3
    textured = shot(seed=2, table_texture=25)[0]
    grey = lambda f: patch(cv2.cvtColor(f.rgb, cv2.COLOR_RGB2GRAY), NEAR_TABLE)  # noqa: E731
    assert grey(nominal()).std() < 0.5 and grey(textured).std() > 4
    for seed in range(6):
        look = R.Realism("harsh", seed).table_look()
        hsv = cv2.cvtColor(look.texture, cv2.COLOR_RGB2HSV)
        assert not R.in_any_range(hsv).any()  # no texel looks like a part's colour
        assert not R.names_of_hsv(R._hsv(look.rgb))


def test_part_tints_stay_inside_their_colour_names():
    moved = 0
    for name in COLOR_RGB:
        want = R.names_of_hsv(R._hsv(COLOR_RGB[name]))
        assert name in want
        for seed in range(20):
            rgb = R.tint_within(name, np.random.default_rng(seed), 1.0)
            assert R.names_of_hsv(R._hsv(rgb)) == want, (name, rgb)
            moved += rgb != COLOR_RGB[name]
    assert moved > 0.8 * 20 * len(COLOR_RGB)
    assert set(HSV_RANGES) == set(COLOR_RGB)


def test_a_cell_paints_its_parts_with_their_tints(panda):
    cell = SimCell(SB, panda, {}, realism={"level": "harsh", "seed": 3})
    try:
        for part in SB.parts:
            body = cell.scene.parts[part.id]
            rgb = tuple(round(255 * c) for c in
                        p.getVisualShapeData(body, physicsClientId=cell.cid)[0][7][:3])
            assert rgb == cell.part_rgb[part.id] != COLOR_RGB[part.color]
            assert part.color in R.names_of_hsv(R._hsv(rgb))
    finally:
        cell.close()


# --- clutter -------------------------------------------------------------------------------

@pytest.mark.parametrize("level,placement", [("realistic", {}),
                                             ("harsh", {"x": 0.1, "y": -0.1, "z": 0.2})])
def test_clutter_stands_outside_the_product_and_is_an_obstacle_not_a_part(panda, level,
                                                                          placement):
    cell = SimCell(DB, panda, placement, realism={"level": level, "seed": 11})
    try:
        items, bodies = cell.clutter, cell.scene.clutter
        assert len(items) == len(bodies) == R.KNOBS["clutter"].levels[R.LEVELS.index(level)]
        roles = [it.role for it in items]
        assert roles.count("target_colour") == 1
        assert roles.count("occluder") == (level == "harsh")
        target = next(it for it in items if it.role == "target_colour")
        assert R.names_of_hsv(R._hsv(target.rgb)) & {pt.color for pt in DB.parts if pt.rests_on}
        centre, half = footprint(DB, cell._built)
        for item in items:
            gap = R.footprint_distance(item.position, centre, half, cell._built.yaw)
            assert gap >= (R.OCCLUDER_GAP if item.role == "occluder" else R.FOOTPRINT_MARGIN)
            assert math.dist(item.position[:2], cell.deposit_world[:2]) > 0.3
            uv = cell.camera.project(item.position)
            assert uv is not None and 0 <= uv[0] < 640 and 0 <= uv[1] < 480
        assert not set(bodies) & set(cell.scene.parts.values())
        assert set(bodies) <= set(cell.motion._obstacles())
        assert set(score(cell)["distances"]) == {pt.id for pt in DB.parts}
    finally:
        cell.close()


def _part_pixels(cell: SimCell) -> int:
    """How many work-camera pixels show a part (pybullet's segmentation, test side only)."""
    cam = cell.camera
    seg = np.asarray(p.getCameraImage(640, 480, cam.view, cam.proj,
                                      renderer=p.ER_TINY_RENDERER,
                                      physicsClientId=cell.cid)[4]).reshape(480, 640)
    return int(np.isin(seg, list(cell.scene.parts.values())).sum())


def test_the_harsh_occluder_hides_part_of_the_product(panda):
    cell = SimCell(SB, panda, {"z": 0.1}, realism={"level": "none", "seed": 2,
                                                    "clutter_occluder": True})
    try:
        [occluder] = cell.clutter
        assert occluder.role == "occluder"
        assert occluder.size[2] > max(pt.position[2] + pt.size[2] / 2 for pt in SB.parts) + 0.1
        hidden = _part_pixels(cell)
        p.resetBasePositionAndOrientation(cell.scene.clutter[0], (2.0, 2.0, -1.0), (0, 0, 0, 1),
                                          physicsClientId=cell.cid)
        shown = _part_pixels(cell)
    finally:
        cell.close()
    assert 300 < shown - hidden < 0.5 * shown


def test_a_bumped_product_pushes_the_clutter_it_runs_into(panda):
    cell = SimCell(SB, panda, {}, realism={"level": "none", "seed": 2, "clutter_occluder": True})
    try:
        body = cell.scene.clutter[0]
        before = p.getBasePositionAndOrientation(body, physicsClientId=cell.cid)[0]
        cell.disturb(0.0, -0.05)  # towards the camera, into the occluder
        after = p.getBasePositionAndOrientation(body, physicsClientId=cell.cid)[0]
        lid = p.getBasePositionAndOrientation(cell.scene.parts["lid"], physicsClientId=cell.cid)
    finally:
        cell.close()
    assert after[1] == pytest.approx(before[1] - 0.05)
    assert lid[0][2] == pytest.approx(cell.initial_poses["lid"]["pos"][2], abs=0.002)


def test_the_3d_view_shows_the_clutter_and_the_tints(panda):
    plain = layout(SB, panda, {})
    assert not [b for b in plain.fixtures if b.name.startswith("clutter")]
    assert [b.rgb for b in plain.parts] == [COLOR_RGB[pt.color] for pt in SB.parts]
    realism = {"level": "harsh", "seed": 3}
    view = layout(SB, panda, {}, realism=realism)
    cell = SimCell(SB, panda, {}, realism=realism)
    try:
        clutter = [b for b in view.fixtures if b.name.startswith("clutter")]
        assert len(clutter) == len(cell.clutter)
        assert [b.rgb for b in clutter] == [it.rgb for it in cell.clutter]
        assert [b.rgb for b in view.parts] == [cell.part_rgb[pt.id] for pt in SB.parts]
        table = next(b for b in view.fixtures if b.name.startswith("table"))
        assert table.rgb != next(b for b in plain.fixtures if b.name.startswith("table")).rgb
        assert view.camera[0] == tuple(float(v) for v in cell.camera.eye)
    finally:
        cell.close()


# --- the bench grid ------------------------------------------------------------------------

def test_the_grid_puts_realism_into_every_job_and_resumes_by_it(tmp_path):
    from app.bench.grid import GridSpec, bench_settings, queue_missing
    from app.store import queries as q
    from app.store.db import open_database

    def spec(level: str | None, seed: int = 0) -> GridSpec:
        return GridSpec(robots=["panda"], products=["SB"], placements=[{"x": 0, "y": 0, "z": 0},
                                                                       {"x": 0.1, "y": 0, "z": 0}],
                        out=tmp_path, realism=level, seed=seed)

    settings = bench_settings(tmp_path, 1, "skip")
    db = open_database(settings.database_url, settings.sqlite_busy_timeout_ms)
    try:
        ids, submitted, _ = queue_missing(db, settings, spec("realistic", 7))
        assert submitted == 2
        jobs = [q.get_job(db, i) for i in ids.values()]
        seeds = [j.scene_options["realism"]["seed"] for j in jobs]
        assert all(j.scene_options["realism"]["level"] == "realistic" for j in jobs)
        assert len(set(seeds)) == 2  # each combination its own draw of the cell
        assert queue_missing(db, settings, spec("realistic", 7))[1] == 0  # found again
        assert queue_missing(db, settings, spec("realistic", 8))[1] == 2
        assert queue_missing(db, settings, spec(None))[1] == 2
        assert queue_missing(db, settings, spec("none"))[1] == 0  # none is the plain cell
    finally:
        db.dispose()


# --- a realistic job through the real worker -----------------------------------------------

@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="1")


@pytest.mark.parametrize("robot, seed", [("panda", 1), ("ur10", 2)])
def test_a_realistic_sb_job_runs_end_to_end(server, sb_drawing, robot, seed):
    """A short job in a randomised cell on two robots: it must go through, and land well."""
    options = {"realism": {"level": "realistic", "seed": seed}}
    with server.client() as c:
        response = c.post("/api/jobs", data={"task": "Disassemble the battery pack",
                                             "robot": robot, "scene": "SB",
                                             "scene_options": json.dumps(options)},
                          files={"cad_image": ("sb.png", sb_drawing, "image/png")})
        assert response.status_code == 202, response.text
        job = wait_for_job(c, response.json()["id"], timeout=240)
        refused = c.post("/api/jobs", data={"task": "Disassemble the battery pack",
                                            "scene_options": '{"realism": {"level": "x"}}'},
                         files={"cad_image": ("sb.png", sb_drawing, "image/png")})
    assert refused.status_code == 422 and "level must be one of" in refused.text
    assert job["scene_options"]["realism"] == {"level": "realistic", "seed": seed}
    metrics = (job.get("result") or {}).get("metrics")
    errors = [s["keypoint"].get("error_mm") for s in job["steps"] if s.get("keypoint")]
    ARTIFACTS.mkdir(exist_ok=True)
    (ARTIFACTS / f"realism-sb-realistic-{robot}.json").write_text(json.dumps(
        {"status": job["status"], "reason": job["reason"], "metrics": metrics,
         "errors_mm": errors}, indent=2))
    assert job["status"] == "succeeded", (job["status"], job["reason"])
    assert [s["status"] for s in job["steps"]] == ["succeeded", "succeeded"]
    assert job["steps"][0]["frame_sha256"]
    assert metrics["all"] >= 0.95, metrics
    assert len(errors) == 2 and all(e is not None and e <= 15.0 for e in errors), errors
