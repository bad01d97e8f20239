"""Cell timings: wall time per sense() and per pick-and-place, OMPL time per query.

`python -m app.sim.bench [n_placements]` scripts ground-truth pick-and-places (lid, then cell)
over the paper's placement grid and prints medians; it reads ground truth, so it measures the
simulator, never the pipeline. `python -m app.sim.bench --robots` prints, per robot, the
median planning time per OMPL query and the simulated time per pick-and-place over the
issue's placements (SB for the big arms, the small device in the uArm's own cell).
"""

from __future__ import annotations

import itertools
import json
import statistics
import sys
import time

import numpy as np
import pybullet as p

from app.pipeline.schemas import Action
from app.sim.cell import SimCell
from app.sim.products import SB, ProductSpec, get_product
from app.sim.robot import load_template

GRID = [{"x": x, "y": y, "z": z}
        for x, y, z in itertools.product((0.0, -0.1, 0.1), (0.0, -0.1), (0.0, 0.1, 0.2))]


def _ground_truth_pick(cell: SimCell, part_id: str) -> Action:
    """Pick a part's top centre (5 cm above it) and drop it at the deposit."""
    pos, _ = p.getBasePositionAndOrientation(cell.scene.parts[part_id], physicsClientId=cell.cid)
    top = np.asarray(pos) + np.array([0.0, 0.0, cell.product.part(part_id).size[2] / 2 + 0.05])
    return Action(type="pick_and_place", object_id=part_id,
                  move_from=tuple(cell.template.to_base(top)), move_to=cell.describe().deposit,
                  description=f"remove the {part_id}")


# Per robot: the product and placements of the done-when list.
ROBOT_RUNS = [
    *[(robot, "SB", [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.1, "y": -0.1, "z": 0.1},
                     {"x": -0.1, "y": 0.0, "z": 0.2}])
      for robot in ("panda", "kuka_iiwa", "ur10", "xarm6")],
    ("uarm_swift_pro", "DEVICE", [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.05, "y": -0.03, "z": 0.0},
                                  {"x": -0.05, "y": 0.0, "z": 0.03}]),
]


def run(n_placements: int = 6, robot: str = "panda", product: ProductSpec = SB,
        placements: list[dict] | None = None) -> dict:
    """Median and max figures over the first n placements of the grid (or the given ones)."""
    template = load_template(robot)
    placements = GRID[:n_placements] if placements is None else placements
    n_placements = len(placements)
    build, sense, pnp, sim, plan, scores, failures = [], [], [], [], [], [], []
    penetration: list[float] = []
    for placement in placements:
        t0 = time.perf_counter()
        cell = SimCell(product, template, placement)
        build.append(time.perf_counter() - t0)
        try:
            for part_id in product.removal_order():
                t0 = time.perf_counter()
                cell.sense()
                sense.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                res = cell.execute(_ground_truth_pick(cell, part_id))
                pnp.append(time.perf_counter() - t0)
                sim.append(res.sim_time)
                plan += [s["planning_time_s"] for s in res.segments
                         if s["planner"] not in ("cartesian", "none", "direct")]  # OMPL only
                penetration.append(res.max_penetration_mm)
                if not res.ok:
                    failures.append({"placement": placement, "part": part_id, "reason": res.reason})
            scores.append(cell.score()["all"])
        finally:
            cell.close()

    def stats(xs: list[float]) -> dict[str, float]:
        return {"median": round(statistics.median(xs), 4), "max": round(max(xs), 4)}

    return {"placements": n_placements, "build_s": stats(build), "sense_s": stats(sense),
            "pick_and_place_wall_s": stats(pnp), "pick_and_place_sim_s": stats(sim),
            "ompl_query_s": stats(plan), "score_all": stats(scores),
            "max_penetration_mm": stats(penetration), "failures": failures}


def robots_table() -> list[dict]:
    """One row per robot: median OMPL query time and simulated time per pick-and-place."""
    rows = []
    for robot, product, placements in ROBOT_RUNS:
        r = run(robot=robot, product=get_product(product), placements=placements)
        rows.append({"robot": robot, "product": product, "placements": len(placements),
                     "ompl_query_median_s": r["ompl_query_s"]["median"],
                     "pick_and_place_sim_median_s": r["pick_and_place_sim_s"]["median"],
                     "pick_and_place_wall_median_s": r["pick_and_place_wall_s"]["median"],
                     "score_all_min": min(r["score_all"].values()),
                     "max_penetration_mm": r["max_penetration_mm"]["max"],
                     "failures": len(r["failures"])})
    return rows


if __name__ == "__main__":
    if sys.argv[1:] == ["--robots"]:
        for row in robots_table():
            print(json.dumps(row))
    else:
        print(json.dumps(run(int(sys.argv[1]) if len(sys.argv) > 1 else 6), indent=2))
