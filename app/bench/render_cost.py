"""What a randomised cell costs to render: median ms per work-camera frame at each realism level.

    python -m app.bench.render_cost [--frames 20] [--levels none,mild,realistic,harsh]

One SB cell on the Panda per level; the levels take turns frame by frame, so a change in the
machine's load falls on all of them alike. A frame is the render plus the sensor model (light,
shadows, noise, blur, JPEG, depth effects); building the cell (texture, clutter) is timed apart.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from app.sim.cell import SimCell
from app.sim.products import PRODUCTS
from app.sim.realism import LEVELS
from app.sim.robot import load_template


def render_costs(levels: list[str], frames: int = 20, product: str = "SB",
                 robot: str = "panda", seed: int = 1) -> dict[str, dict[str, float]]:
    """Per level: median and 90th-percentile ms per frame, and the cell's build time in ms."""
    cells, build = {}, {}
    SimCell(PRODUCTS[product], load_template(robot), {}).close()  # warm the caches first
    try:
        for level in levels:
            t0 = time.perf_counter()
            cells[level] = SimCell(PRODUCTS[product], load_template(robot), {},
                                   realism={"level": level, "seed": seed})
            build[level] = (time.perf_counter() - t0) * 1000
        times: dict[str, list[float]] = {level: [] for level in levels}
        for _ in range(frames):
            for level, cell in cells.items():
                t0 = time.perf_counter()
                cell.camera.render()  # no cache: every call is a new frame
                times[level].append((time.perf_counter() - t0) * 1000)
    finally:
        for cell in cells.values():
            cell.close()
    return {level: {"median_ms": statistics.median(ts),
                    "p90_ms": sorted(ts)[int(0.9 * (len(ts) - 1))],
                    "build_ms": build[level]} for level, ts in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--levels", default=",".join(LEVELS))
    args = parser.parse_args()
    load = os.getloadavg()[0]
    costs = render_costs([lv.strip() for lv in args.levels.split(",") if lv.strip()],
                         args.frames)
    base = costs.get("none", {}).get("median_ms")
    print(f"{args.frames} frames per level, 640x480, load average {load:.1f} on "
          f"{os.cpu_count()} cores")
    print("| level | median ms/frame | p90 | x none | cell build ms |")
    print("|---|---|---|---|---|")
    for level, c in costs.items():
        ratio = f"{c['median_ms'] / base:.2f}" if base else "-"
        print(f"| {level} | {c['median_ms']:.0f} | {c['p90_ms']:.0f} | {ratio} | "
              f"{c['build_ms']:.0f} |")


if __name__ == "__main__":
    main()
