"""A cell of its own, derived (`product_origin: suggested`): an arm standing where the standard
cell's product is out of its reach gets a product origin in front of it that the solver has
checked, the same in every process, and passes its dry run there."""

from __future__ import annotations

import math

from app.sim.cell import SimCell, resolved_with_home
from app.sim.products import PRODUCTS
from app.sim.robot import load_template
from app.sim.robot_urdf import derived
from app.sim.validate import dry_run, failure_summary
from app.sim.world import PRODUCT_ORIGIN


def _far_uarm():
    """The uArm 0.45 m from the standard product (it reaches 0.32 m), asking for a cell of its
    own: the product origin suggested, its own deposit kept, the marker derived."""
    uarm = load_template("uarm_swift_pro")
    return uarm.model_copy(update={
        "base_pose": uarm.base_pose.model_copy(update={"xyz": (0.0, -0.05, 0.0)}),
        "product_origin": "suggested", "marker_to_base": None})


def test_a_far_arm_gets_a_product_origin_it_reaches_and_passes_there():
    far = _far_uarm()
    # In the standard cell it fails: the product is beyond the cup's reach pointing down.
    standard = dry_run(far.model_copy(update={"product_origin": None}),
                       products=(PRODUCTS["DEVICE"],))
    assert not standard["ok"]
    workspace = next(c for c in standard["checks"] if c["name"] == "workspace")
    assert not workspace["ok"]
    resolved = resolved_with_home(far)
    origin = resolved.product_origin
    # No base move reaches it: the advice is the cell of its own, at the origin it would get.
    assert "give the robot a cell of its own, product_origin: suggested" in \
        workspace["suggestion"], workspace["suggestion"]
    assert f"({origin[0]:.3f}, {origin[1]:.3f}, {origin[2]:.3f})".replace("-0.000", "0.000") \
        in workspace["suggestion"].replace("-0.000", "0.000")
    assert origin != "suggested" and origin != PRODUCT_ORIGIN
    base = far.base_pose.xyz
    # In front of the base, within the reach, on the table.
    assert math.dist(origin[:2], base[:2]) < far.reach and origin[2] == 0.0
    assert derived(resolved)["product_origin"]["from"].startswith("suggested: ")
    with SimCell(PRODUCTS["DEVICE"], far, {}) as cell:  # a job's cell derives the same
        assert cell.product_origin() == origin
    report = dry_run(far)
    assert report["ok"], failure_summary(report)
    assert report["derived"]["resolved"]["product_origin"] == list(origin)
    assert "product_origin" in report["derived"]["resolved"]["derived"]
