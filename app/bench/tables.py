"""tables.md: robot x product means of the three metrics next to the paper's Tables 6-8,
and the perception error per cell."""

from __future__ import annotations

import statistics
from collections import Counter
from typing import Any

import numpy as np

from app.bench.rows import METRICS, parse_errors

# The paper's Tables 6-8 (mean Eq. 2 score over 18 placements), columns SB DB SBDS DBDS FB.
PAPER_PRODUCTS = ("SB", "DB", "SBDS", "DBDS", "FB")
PAPER: dict[str, dict[str, tuple[float, ...]]] = {
    "cells": {"panda": (0.459, 0.429, 0.689, 0.463, 0.366),
              "ur10": (0.508, 0.414, 0.686, 0.523, 0.285),
              "kuka_iiwa": (0.509, 0.647, 0.789, 0.720, 0.284)},
    "cells_and_case": {"panda": (0.727, 0.618, 0.730, 0.537, 0.470),
                       "ur10": (0.664, 0.542, 0.676, 0.543, 0.398),
                       "kuka_iiwa": (0.713, 0.734, 0.736, 0.745, 0.400)},
    "all": {"panda": (0.688, 0.648, 0.757, 0.578, 0.489),
            "ur10": (0.646, 0.546, 0.686, 0.572, 0.409),
            "kuka_iiwa": (0.654, 0.765, 0.756, 0.755, 0.416)},
}
TITLES = {"cells": "Cells only (paper Table 6)",
          "cells_and_case": "Cells and case (paper Table 7)",
          "all": "All parts (paper Table 8)"}
TARGET_ALL = 0.95  # the bar for every cell of the all-parts table
FAR_OFF_MM = 15.0  # a perceived point this far from every part of the target's colour


def paper_value(metric: str, robot: str, product: str) -> float | None:
    """The paper's mean for this cell, if it reports one."""
    row = PAPER[metric].get(robot)
    if row is None or product not in PAPER_PRODUCTS:
        return None
    return row[PAPER_PRODUCTS.index(product)]


def _order(values: list[str]) -> list[str]:
    return list(dict.fromkeys(values))


def cell_means(rows: list[dict[str, Any]], metric: str) -> dict[tuple[str, str], float]:
    """Mean of `metric` per (robot, product); a run without a score counts as 0 (as a run
    that moved nothing would score little, and it must not vanish from the mean)."""
    groups: dict[tuple[str, str], list[float]] = {}
    for r in rows:
        value = r.get(metric)
        groups.setdefault((r["robot"], r["product"]), []).append(
            float(value) if value is not None else 0.0)
    return {k: statistics.fmean(v) for k, v in groups.items()}


def metric_table(rows: list[dict[str, Any]], metric: str) -> str:
    """One Markdown table: robots as rows, products as columns, 'ours (paper)' in each cell."""
    robots, products = _order([r["robot"] for r in rows]), _order([r["product"] for r in rows])
    means = cell_means(rows, metric)
    lines = [f"### {TITLES[metric]}", "",
             "| robot | " + " | ".join(products) + " | mean |",
             "|---|" + "---:|" * (len(products) + 1)]
    for robot in robots:
        cells, mine = [], []
        for product in products:
            if (robot, product) not in means:
                cells.append("")
                continue
            value = means[(robot, product)]
            mine.append(value)
            paper = paper_value(metric, robot, product)
            cells.append(f"{value:.3f}" + (f" ({paper:.3f})" if paper is not None else ""))
        mean = f"{statistics.fmean(mine):.3f}" if mine else ""
        lines.append(f"| {robot} | " + " | ".join(cells) + f" | {mean} |")
    return "\n".join(lines)


def failure_table(rows: list[dict[str, Any]]) -> str:
    """Runs per failure reason, overall and per robot x product cell."""
    counts = Counter(r["failure_reason"] or "none (succeeded)" for r in rows)
    lines = ["### Failure reasons", "", "| reason | runs |", "|---|---:|"]
    lines += [f"| {reason} | {n} |" for reason, n in counts.most_common()]
    per_cell: dict[tuple[str, str], Counter[str]] = {}
    for r in rows:
        if r["failure_reason"]:
            per_cell.setdefault((r["robot"], r["product"]), Counter())[r["failure_reason"]] += 1
    if per_cell:
        lines += ["", "| robot | product | failed runs | reasons |", "|---|---|---:|---|"]
        for (robot, product), c in sorted(per_cell.items()):
            reasons = ", ".join(f"{k} x{n}" for k, n in c.most_common())
            lines.append(f"| {robot} | {product} | {sum(c.values())} | {reasons} |")
    return "\n".join(lines)


def _farthest_part(row: dict[str, Any]) -> str:
    """The part left farthest from its goal in a run (its name without the index)."""
    dists = {k[2:]: float(v) for k, v in row.items() if k.startswith("d_") and v not in (None, "")}
    if not dists:
        return "no score"
    return max(dists, key=dists.__getitem__).rstrip("0123456789").rstrip("_")


def shortfall_table(rows: list[dict[str, Any]]) -> str:
    """Cells of the all-parts table under the target, with what went wrong in them."""
    means = cell_means(rows, "all")
    short = sorted((k, v) for k, v in means.items() if v < TARGET_ALL)
    lines = [f"### Cells under {TARGET_ALL} (all parts)", ""]
    if not short:
        return "\n".join(lines + [f"Every robot x product cell is at least {TARGET_ALL}."])
    lines += ["| robot | product | mean | runs under target | their reasons | farthest part "
              "in those runs |", "|---|---|---:|---:|---|---|"]
    for (robot, product), mean in short:
        mine = [r for r in rows if (r["robot"], r["product"]) == (robot, product)]
        low = [r for r in mine if (r.get("all") or 0.0) < TARGET_ALL]
        reasons = Counter(r["failure_reason"] or "low score, no failure" for r in low)
        far = Counter(_farthest_part(r) for r in low)
        lines.append(f"| {robot} | {product} | {mean:.3f} | {len(low)}/{len(mine)} | "
                     + ", ".join(f"{k} x{n}" for k, n in reasons.most_common()) + " | "
                     + ", ".join(f"{k} x{n}" for k, n in far.most_common()) + " |")
    return "\n".join(lines)


def perception_table(rows: list[dict[str, Any]]) -> str:
    """Per robot x product: median, 95th percentile and max of every step's error (mm)."""
    errors: dict[tuple[str, str], list[float]] = {}
    for r in rows:
        errors.setdefault((r["robot"], r["product"]), []).extend(parse_errors(r))
    lines = ["### Perception error", "",
             "Distance from each step's perceived point to the ground-truth top-face centre of "
             "the nearest part of the target's colour, over the steps that recorded one.", "",
             "| robot | product | steps | median (mm) | p95 (mm) | max (mm) |",
             "|---|---|---:|---:|---:|---:|"]
    for (robot, product), errs in errors.items():
        if not errs:
            lines.append(f"| {robot} | {product} | 0 | | | |")
            continue
        lines.append(f"| {robot} | {product} | {len(errs)} | {statistics.median(errs):.1f} | "
                     f"{float(np.percentile(errs, 95)):.1f} | {max(errs):.1f} |")
    return "\n".join(lines)


def summary_lines(rows: list[dict[str, Any]], wall_s: float | None) -> str:
    """Run counts and timings in one paragraph."""
    ok = sum(int(r["success"]) for r in rows)
    walls = [r["wall_s"] for r in rows if r["wall_s"] is not None]
    sims = [r["sim_time_s"] for r in rows if r["sim_time_s"]]
    parts = [f"{len(rows)} runs, {ok} went through every step."]
    if wall_s is not None:
        parts.append(f"This invocation took {wall_s:.0f} s wall.")
    if walls:
        parts.append(f"Job wall time median {statistics.median(walls):.2f} s "
                     f"(sum {sum(walls):.0f} s), simulated time median "
                     f"{statistics.median(sims) if sims else 0:.1f} s.")
    return " ".join(parts)


def _level(row: dict[str, Any]) -> str:
    return row.get("realism") or "none"


def robustness_table(rows: list[dict[str, Any]]) -> str:
    """All-parts mean per robot x product (rows) and realism level (columns)."""
    levels = _order([_level(r) for r in rows])
    means = {level: cell_means([r for r in rows if _level(r) == level], "all")
             for level in levels}
    cells = _order([(r["robot"], r["product"]) for r in rows])
    lines = ["### All parts by realism level", "",
             "| robot | product | " + " | ".join(levels) + " |",
             "|---|---|" + "---:|" * len(levels)]
    for robot, product in cells:
        values = [means[lv].get((robot, product)) for lv in levels]
        lines.append(f"| {robot} | {product} | "
                     + " | ".join("" if v is None else f"{v:.3f}" for v in values) + " |")
    return "\n".join(lines)


def cost_table(rows: list[dict[str, Any]]) -> str:
    """Per level: runs, scores, perception error and the job wall time against the first level.

    The levels' jobs alternate in one run, so load on the machine falls on each alike and the
    ratio of their summed wall times is the cost of one level's grid against the other's."""
    levels = _order([_level(r) for r in rows])
    lines = ["### Levels side by side", "",
             f"Steps far off: perception error over {FAR_OFF_MM:g} mm (a wrong object or a bad "
             "point). Wall: job run time (start to end) summed over the level's runs.", "",
             "| level | runs | went through | all parts mean | min run | perception median (mm) "
             "| p95 (mm) | steps far off | job wall median (s) | wall sum (s) | x first |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    base = None
    for level in levels:
        mine = [r for r in rows if _level(r) == level]
        scores = [float(r["all"]) if r.get("all") is not None else 0.0 for r in mine]
        errs = [e for r in mine for e in parse_errors(r)]
        walls = [float(r["wall_s"]) for r in mine if r.get("wall_s") is not None]
        total = sum(walls)
        base = total if base is None else base
        err = (f"{statistics.median(errs):.1f} | {float(np.percentile(errs, 95)):.1f}"
               if errs else " | ")
        lines.append(
            f"| {level} | {len(mine)} | {sum(int(r['success']) for r in mine)} | "
            f"{statistics.fmean(scores):.3f} | {min(scores):.3f} | {err} | "
            f"{sum(e > FAR_OFF_MM for e in errs)} | "
            f"{statistics.median(walls) if walls else 0:.2f} | {total:.0f} | "
            f"{total / base if base else 0:.2f} |")
    return "\n".join(lines)


def _grid_blocks(rows: list[dict[str, Any]]) -> list[str]:
    """The paper's three tables, the shortfall, perception and failure tables of some runs."""
    blocks = ["Each cell: our mean over the placements (the paper's mean in brackets, where it "
              "has one).", ""]
    for metric in METRICS:
        blocks += [metric_table(rows, metric), ""]
    return blocks + [shortfall_table(rows), "", perception_table(rows), "",
                     *tools_block(rows), failure_table(rows), ""]


def tools_block(rows: list[dict[str, Any]]) -> list[str]:
    """Which tool took the parts, per robot and product, and what the tool changes cost
    (nothing when no robot took a part with the jaws or changed a tool)."""
    def total(group: list[dict[str, Any]], key: str) -> float:
        return sum(float(r.get(key) or 0) for r in group)

    if not any(total([r], "parts_by_jaws") or total([r], "tool_changes") for r in rows):
        return []
    lines = ["### Tools", "", "Parts taken by each tool over the runs, and the tool changes "
             "made (their time on the cell's clock, per run).", "",
             "| robot | product | parts by the cup | by the jaws | changes per run | change "
             "time per run (s) |", "|---|---|---:|---:|---:|---:|"]
    for robot in _order([r["robot"] for r in rows]):
        for product in _order([r["product"] for r in rows if r["robot"] == robot]):
            group = [r for r in rows if r["robot"] == robot and r["product"] == product]
            lines.append(f"| {robot} | {product} | {total(group, 'parts_by_cup'):g} | "
                         f"{total(group, 'parts_by_jaws'):g} | "
                         f"{total(group, 'tool_changes') / len(group):.2f} | "
                         f"{total(group, 'tool_change_s') / len(group):.1f} |")
    return [*lines, ""]


def render_tables(rows: list[dict[str, Any]], *, wall_s: float | None = None,
                  header: str = "") -> str:
    """The whole tables.md text; with several realism levels, them side by side, then each."""
    models = _order([r.get("models") or "symbolic" for r in rows])
    blocks = ["# Benchmark grid", "", header, f"Models: {'; '.join(models)}", "",
              summary_lines(rows, wall_s), ""]
    levels = _order([_level(r) for r in rows])
    if len(levels) == 1:
        return "\n".join(blocks + _grid_blocks(rows))
    blocks += ["## Realism levels side by side", "", robustness_table(rows), "",
               cost_table(rows), ""]
    for level in levels:
        mine = [r for r in rows if _level(r) == level]
        blocks += [f"## Realism {level}", "", summary_lines(mine, None), "", *_grid_blocks(mine)]
    return "\n".join(blocks)
