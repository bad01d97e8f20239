"""Proves a robot template before it is accepted: a dry run of the work in scratch worlds.

`dry_run` loads the URDF, builds the cell the jobs would build and runs real pick-and-place
primitives on the small and the large product at the corners of the paper's placement grid,
with the full self-collision check (every pair of links that are not adjacent) and the
cell's obstacles. Every check reports what it found, and when it fails what failed (links,
obstacles, segment, configuration) and, where the cause is clear, what to change in the
template. Nothing here is a model of the product the pipeline could see: the pick points
come from the product's specification at the nominal placement, as a perfect perception
would give them; a check that fails with perfect perception fails in every job.

The checks live by what they check: app.sim.validate_robot (the URDF and the template's names,
the tool axis and what reaches past the cup, the reach, home), app.sim.validate_view (the marker
and the product in the camera's view) and app.sim.validate_picks (the deposit, the work against
the tool-down workspace, the picks), with app.sim.validate_advice (what to change, from the
cause, checked by the solver) and app.sim.workspace (the workspace, a suggested home and
deposit); app.sim.validate_report holds the report. The products picked and the placements are
those the template is offered (RobotTemplate.envelope and products, or their defaults).
"""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import Any

from app.sim.cell import SimCell
from app.sim.cell_suggestions import suggest_home
from app.sim.products import PRODUCTS, ProductSpec
from app.sim.robot import RobotTemplate
from app.sim.robot_fields import SMALL_ENVELOPE, STANDARD_ENVELOPE
from app.sim.robot_urdf import derived
from app.sim.validate_adjust import MAX_ROUNDS, adjusted_check, advised_change, with_change
from app.sim.validate_picks import (
    MAX_PENETRATION_MM,
    check_deposit,
    check_picks,
    check_workspace,
)
from app.sim.validate_report import Check, Report
from app.sim.validate_robot import (
    check_home,
    check_reach,
    check_tool_axis,
    check_tool_clear,
    check_urdf,
)
from app.sim.validate_view import check_marker, check_view, views
from app.sim.workspace import tool_down_workspace

__all__ = ["CORNERS", "MAX_PENETRATION_MM", "SMALL_CORNERS", "Check", "Report", "dry_run",
           "failure_summary"]

# The corners of the paper's placement grid (x -0.1..0.1, y -0.1..0, z 0..0.2 m): a template
# that works there works inside. A robot with a product origin of its own (a desktop arm in
# a small cell) is tried at the corners of a 10 x 3 x 3 cm box instead. A template may declare
# an envelope of its own (RobotTemplate.envelope), and the products it will be offered.
CORNERS = STANDARD_ENVELOPE.corners()
SMALL_CORNERS = SMALL_ENVELOPE.corners()


def dry_run(template: RobotTemplate, products: tuple[ProductSpec, ...] | None = None,
            placements: list[dict[str, float]] | None = None) -> dict[str, Any]:
    """`one_dry_run`, again with its own checked advice applied to the fields the template
    lets it adjust (app/sim/validate_adjust.py); what it changed in `derived.adjusted`."""
    report, rounds, fields = one_dry_run(template, products, placements), [], {}
    while not report["ok"] and len(rounds) < MAX_ROUNDS:
        found = advised_change(report, template)
        if found is None:
            break
        change, advice = found
        changed = with_change(template, change)
        if changed == template:  # advice already taken that did not fix it: not again
            break
        template = changed
        rounds.append({"change": change, "advice": advice})
        fields.update(change)
        placements = None if "envelope" in change else placements
        report = one_dry_run(template, products, placements)
    if rounds:
        report["checks"].insert(0, asdict(adjusted_check(rounds)))
        report["derived"]["adjusted"] = {"rounds": rounds, "fields": fields}
    return report


def one_dry_run(template: RobotTemplate, products: tuple[ProductSpec, ...] | None = None,
                placements: list[dict[str, float]] | None = None) -> dict[str, Any]:
    """The validation report of `template`, never raising for what the template gets wrong:
    {"ok", "robot", "checks": [{"name", "ok", "detail", "suggestion", "data"}], "views":
    {"camera", "overview": PNG data URIs}, "derived": what the template left out and what the
    dry run computed (the values resolved from the URDF, the tool-down workspace, a suggested
    home, the envelope and products proved, per product the placements it served), "advice":
    each suggestion once, "seconds"}."""
    t0 = time.perf_counter()
    report = Report(template.name)
    urdf_check, resolved = check_urdf(template)
    if not report.add(urdf_check).ok or resolved is None:
        return report.to_dict(time.perf_counter() - t0)
    unknown = [n for n in template.offered_products() if n not in PRODUCTS]
    if products is None and unknown:
        report.add(Check("products_known", False, f"products {', '.join(unknown)} are not "
                         "built-in products", f"products: a list of {', '.join(PRODUCTS)}"))
        return report.to_dict(time.perf_counter() - t0)
    products = products or tuple(PRODUCTS[n] for n in template.offered_products())
    placements = placements or template.proved_envelope().corners()
    try:
        cell = SimCell(products[0], resolved, {})
    except Exception as exc:  # an ActFlexError, or pybullet's plain errors for a bad template
        report.add(Check("cell_builds", False, f"the cell cannot be built: {exc}"))
        return report.to_dict(time.perf_counter() - t0)
    with cell:
        resolved = cell.template  # with the suggested home when the template gave none
        # Rendered first, before any check adds probe bodies to the cell's world.
        report.views = views(cell)
        if not report.add(check_tool_axis(cell)).ok:  # the work along a wrong axis says nothing
            return report.to_dict(time.perf_counter() - t0)
        report.add(check_tool_clear(cell))
        report.add(check_reach(cell))
        workspace = tool_down_workspace(cell)
        home = suggest_home(cell) if template.home is not None else \
            {"home": list(resolved.home), "ok": derived(resolved).get("home", {}).get("ok", True),
             "detail": derived(resolved).get("home", {}).get("from", "")}
        report.add(check_home(cell, home))
        report.add(check_marker(cell))
        report.add(check_view(cell, home))
        deposit_check = report.add(check_deposit(cell, workspace, products))
        reach_check = report.add(check_workspace(cell, workspace, placements, products))
    picks = []
    for product in products:
        for placement in placements:
            picks.append(report.add(check_picks(resolved, product, placement, workspace,
                                                reach_check, deposit_check)))
    report.derived = {"resolved": resolved_view(template, resolved), "workspace": workspace,
                      "home_suggested": home,
                      "envelope": template.proved_envelope().model_dump(),
                      "products": [p.name for p in products],
                      "placements": placements, "placements_served": served(picks)}
    return report.to_dict(time.perf_counter() - t0)


def served(picks: list[Check]) -> dict[str, list[dict[str, Any]]]:
    """Per product, each placement the dry run picked it at and whether every part came off
    there: {product: [{"placement", "ok", "cause", "check", "detail"}]}, from the pick checks
    (no pick of its own). A failure's cause is the pick's (height, radius, collision,
    penetration, off_deposit, or the motion's reason); its detail is the check's."""
    out: dict[str, list[dict[str, Any]]] = {}
    for check in picks:
        out.setdefault(check.data["product"], []).append({
            "placement": check.data["placement"], "ok": check.ok,
            "cause": None if check.ok else check.data.get("cause"), "check": check.name,
            "detail": None if check.ok else check.detail})
    return out


def resolved_view(template: RobotTemplate, resolved: RobotTemplate) -> dict[str, Any]:
    """The template's values as the dry run used them, by URDF name, and where each value the
    template left out came from."""
    info = derived(resolved)
    out = {"arm_joints": info.get("arm_joints"), "tool_link": info.get("tool_link"),
           "mount_link": info.get("mount_link"), "tool_offset": resolved.tool_offset,
           "home": resolved.home, "max_velocity": resolved.max_velocity,
           "max_acceleration": resolved.max_acceleration, "max_effort": resolved.max_effort,
           "marker_to_base": list(resolved.marker_to_base or ()),
           "deposit": list(resolved.deposit) if resolved.deposit else None,
           "product_origin": list(resolved.product_origin) if resolved.product_origin else None,
           "dropped_links": info.get("dropped_links", []), "derived": {}}
    for field in ("max_velocity", "max_acceleration", "max_effort", "marker_to_base", "home",
                  "deposit", "product_origin"):
        if field in info and getattr(template, field) in (None, "suggested"):
            out["derived"][field] = info[field]["from"]
    return out


MAX_PICKS_SAID = 3  # failed picks written out in full; the others by name


def failure_summary(report: dict[str, Any]) -> str:
    """The failed checks of a report as one message: what failed, and what to change; a
    suggestion given once, and past the first few failed picks only their names (the report
    has every one)."""
    lines, said, picks_left = [], {}, []
    failed = [c for c in report["checks"] if not c["ok"]]
    picks = [c for c in failed if c["name"].startswith("pick_")]
    for c in failed:
        if c in picks[MAX_PICKS_SAID:]:
            picks_left.append(c["name"])
            continue
        advice = ""
        if c.get("suggestion"):
            first = said.setdefault(c["suggestion"], c["name"])
            advice = f" Suggestion: {c['suggestion']}" if first == c["name"] else \
                f" Suggestion: as for {first}."
        lines.append(f"{c['name']}: {c['detail']}.{advice}")
    if picks_left:
        lines.append(f"and {len(picks_left)} more picks failed: {', '.join(picks_left)}")
    return f"robot {report['robot']!r} failed validation: " + " | ".join(lines)
