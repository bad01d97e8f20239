"""Proves a robot template before it is accepted: a dry run of the work in scratch worlds.

`dry_run` loads the URDF, builds the cell the jobs would build and runs real pick-and-place
primitives on the small and the large product at the corners of the paper's placement grid,
with the full self-collision check (every pair of links that are not adjacent) and the
cell's obstacles. Every check reports what it found, and when it fails what failed (links,
obstacles, segment, configuration) and, where the cause is clear, what to change in the
template. Nothing here is a model of the product the pipeline could see: the pick points
come from the product's specification at the nominal placement, as a perfect perception
would give them; a check that fails with perfect perception fails in every job.

The checks live by what they check: app.sim.validate_robot (the URDF, the tool axis, the reach,
home), app.sim.validate_view (the marker and the product in the camera's view) and
app.sim.validate_picks (the deposit and the picks); app.sim.validate_report holds the report.
"""

from __future__ import annotations

import time
from typing import Any

from app.sim.cell import SimCell
from app.sim.products import DEVICE, FB, SB, ProductSpec
from app.sim.robot import RobotTemplate
from app.sim.validate_picks import MAX_PENETRATION_MM, check_deposit, check_picks
from app.sim.validate_report import Check, Report
from app.sim.validate_robot import check_home, check_reach, check_tool_axis, check_urdf
from app.sim.validate_view import check_marker, check_view, views

__all__ = ["CORNERS", "MAX_PENETRATION_MM", "SMALL_CORNERS", "Check", "Report", "dry_run",
           "failure_summary"]

# The corners of the paper's placement grid (x -0.1..0.1, y -0.1..0, z 0..0.2 m): a template
# that works there works inside. A robot with a product origin of its own (a desktop arm in
# a small cell) is tried at the corners of a 10 x 3 x 3 cm box instead.
CORNERS = [{"x": x, "y": y, "z": z} for x in (-0.1, 0.1) for y in (-0.1, 0.0) for z in (0.0, 0.2)]
SMALL_CORNERS = [{"x": x, "y": y, "z": z}
                 for x in (-0.05, 0.05) for y in (-0.03, 0.0) for z in (0.0, 0.03)]


def dry_run(template: RobotTemplate, products: tuple[ProductSpec, ...] | None = None,
            placements: list[dict[str, float]] | None = None) -> dict[str, Any]:
    """The validation report of `template`, never raising for what the template gets wrong:
    {"ok", "robot", "checks": [{"name", "ok", "detail", "suggestion", "data"}], "views":
    {"camera", "overview": PNG data URIs}, "seconds"}."""
    t0 = time.perf_counter()
    report = Report(template.name)
    if not report.add(check_urdf(template)).ok:
        return report.to_dict(time.perf_counter() - t0)
    own_cell = template.product_origin is not None
    products = products or ((DEVICE,) if own_cell else (SB, FB))
    placements = placements or (SMALL_CORNERS if own_cell else CORNERS)
    try:
        cell = SimCell(products[0], template, {})
    except Exception as exc:  # an ActFlexError, or pybullet's plain errors for a bad template
        report.add(Check("cell_builds", False, f"the cell cannot be built: {exc}"))
        return report.to_dict(time.perf_counter() - t0)
    with cell:
        report.add(check_tool_axis(cell))
        report.add(check_reach(cell))
        report.add(check_home(cell))
        report.add(check_marker(cell))
        report.add(check_view(cell))
        report.add(check_deposit(cell))
        report.views = views(cell)
    for product in products:
        for placement in placements:
            report.add(check_picks(template, product, placement))
    return report.to_dict(time.perf_counter() - t0)


def failure_summary(report: dict[str, Any]) -> str:
    """The failed checks of a report as one message: what failed, and what to change."""
    lines = []
    for c in report["checks"]:
        if not c["ok"]:
            advice = f" Suggestion: {c['suggestion']}" if c.get("suggestion") else ""
            lines.append(f"{c['name']}: {c['detail']}.{advice}")
    return f"robot {report['robot']!r} failed validation: " + " | ".join(lines)
