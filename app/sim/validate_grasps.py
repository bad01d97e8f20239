"""The dry run's picks for a robot with parallel jaws: which of a product's parts the jaws can
hold, from the product's data (the dry run knows the parts, as its cup picks do), and the
grasp a perfect perception would give for each.

A part fits when its narrower side, with the scoring's room either side, is within the stroke
and it is thick enough to hold (the thresholds of app/pipeline/grasps.py). The dry run picks
every part that fits, in removal order, with the parts that do not fit and come before it
left out of the cell (a person or another tool would take them), and names the parts the
jaws cannot hold and why.
"""

from __future__ import annotations

import math

import numpy as np

from app.pipeline.grasps import BELOW_TIP_M, MIN_PAD_M, MIN_SIDE_M, grip_depth
from app.pipeline.schemas import Action, Grasp
from app.sim.products import ProductSpec
from app.sim.robot import RobotTemplate


def jaw_plan(product: ProductSpec, template: RobotTemplate
             ) -> tuple[list[str], list[str], dict[str, str]]:
    """The parts the jaws pick in removal order, the parts left out of the cell for them,
    and why each part they cannot hold is refused."""
    jaw = template.tools.parallel_jaw if template.tools is not None else None
    assert jaw is not None, "a robot with jaws"
    picks, refused = [], {}
    for part_id in product.removal_order():
        width, height = min(product.part(part_id).size[:2]), product.part(part_id).size[2]
        if width + 2 * MIN_SIDE_M > jaw.stroke:
            refused[part_id] = (f"too_wide: {width * 100:.1f} cm across its narrow side, the "
                                f"jaws open {jaw.stroke * 100:g} cm")
        elif height < BELOW_TIP_M + MIN_PAD_M:
            refused[part_id] = f"too_flat: {height * 100:.1f} cm thin"
        else:
            picks.append(part_id)
    order = product.removal_order()
    last = max((order.index(pid) for pid in picks), default=-1)
    left_out = [pid for pid in order[:last] if pid in refused]
    return picks, left_out, refused


def jaw_action(product: ProductSpec, part_id: str, pick_world: np.ndarray, yaw_world: float,
               template: RobotTemplate, deposit: tuple[float, float, float]) -> Action:
    """The jaws' pick of a part whose pick point (`pick_world`, above its top centre) and
    turn in the world are known: across its narrower side, as deep as the grasp scoring's."""
    part = product.part(part_id)
    jaw = template.tools.parallel_jaw if template.tools is not None else None
    assert jaw is not None, "a robot with jaws"
    narrow_y = part.size[1] <= part.size[0]  # close along the part's y axis when it is narrower
    yaw = yaw_world + (math.pi / 2 if narrow_y else 0.0) - template.base_pose.rpy[2]
    top = pick_world[2] - template.marker_to_base[2]
    depth = grip_depth(part.size[2], jaw.finger_length)
    pick = template.to_base(pick_world)
    tips_z = float(template.to_base((pick_world[0], pick_world[1], top - depth))[2])
    return Action(type="pick_and_place", object_id=part_id, move_from=tuple(pick),
                  move_to=deposit, description=f"remove the {part_id} with the jaws",
                  tool="parallel_jaw",
                  grasp=Grasp(yaw=yaw, width=min(part.size[:2]), z=tips_z))
