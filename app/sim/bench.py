"""Cell timings: wall time per sense() and per pick-and-place, OMPL time per query.

`python -m app.sim.bench [n_placements]` scripts ground-truth pick-and-places (lid, then cell)
over the paper's placement grid and prints medians; it reads ground truth, so it measures the
simulator, never the pipeline.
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
from app.sim.products import SB, ProductSpec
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


def run(n_placements: int = 6, robot: str = "panda", product: ProductSpec = SB) -> dict:
    """Median and max figures over the first n placements of the grid."""
    template = load_template(robot)
    build, sense, pnp, sim, plan, scores, failures = [], [], [], [], [], [], []
    for placement in GRID[:n_placements]:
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
                plan += [s["planning_time_s"] for s in res.segments if s["planner"] == "RRTConnect"]
                if not res.ok:
                    failures.append({"placement": placement, "part": part_id, "reason": res.reason})
            scores.append(cell.score()["all"])
        finally:
            cell.close()

    def stats(xs: list[float]) -> dict[str, float]:
        return {"median": round(statistics.median(xs), 4), "max": round(max(xs), 4)}

    return {"placements": n_placements, "build_s": stats(build), "sense_s": stats(sense),
            "pick_and_place_wall_s": stats(pnp), "pick_and_place_sim_s": stats(sim),
            "ompl_query_s": stats(plan), "score_all": stats(scores), "failures": failures}


if __name__ == "__main__":
    print(json.dumps(run(int(sys.argv[1]) if len(sys.argv) > 1 else 6), indent=2))
