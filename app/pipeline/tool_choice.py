"""The jaws' side of a step's grip choice: the grasp candidates for the step's part from what
the cell believes (app/pipeline/grasps.py), and the grips that carry them to the action module.

A robot with parallel jaws gets its part's candidates scored before any action is asked for.
The feasible ones are tried in order, as the cup's grip points are; with none, the step ends
with `no_grasp` and every refused candidate's reason, unless the robot also has the cup.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.pipeline import belief as beliefs
from app.pipeline import grasps
from app.pipeline.grips import Grip, base_xy
from app.pipeline.job import Step, describe_part
from app.pipeline.schemas import Entity
from app.pipeline.sensing import Sensed
from app.vision.colors import canonical
from app.vision.depth import ROBOT_M, clean_heights

CLOUD_PX = 4000  # depth-image pixels mapped to the base frame for the fingers' clearance
CLOUD_RADIUS_M = 0.25  # of the part's centre: farther points cannot be under a finger
CLOUD_MIN_M = 0.005  # above the table: lower is the table itself


@dataclass
class GraspPlan:
    """The candidates for one part (scored, feasible first) and the believed part."""

    candidates: list[grasps.GraspCandidate] = field(default_factory=list)
    target: dict[str, Any] | None = None
    problem: str | None = None  # why there are no candidates at all

    def feasible(self) -> list[grasps.GraspCandidate]:
        return [c for c in self.candidates if c.ok]

    def reason(self) -> str:
        """Why no grasp is feasible, in words."""
        return self.problem or grasps.refusal(self.candidates)

    def record(self) -> dict[str, Any]:
        """The plan as the step's outcome keeps it: every candidate, refused ones with why."""
        return {"target": self.target, "problem": self.problem,
                "feasible": [c.record() for c in self.feasible()],
                "refused": [c.record() for c in self.candidates if not c.ok]}


def plan_grasps(step: Step, entity: Entity, sensed: Sensed,
                point: tuple[float, float, float]) -> GraspPlan | None:
    """The jaws' candidates for the step's part seen at `point`; None for a robot without
    jaws. The belief is the job's when it rehearses (observed on this frame already), else
    one built from this frame alone."""
    info = step.info
    if info.jaw is None:
        return None
    belief = step.belief
    if belief is None:
        colour = canonical(entity.color) if entity.color else None
        colours = beliefs.plan_colours(step.plan) if step.plan is not None else (
            {colour: [entity.name]} if colour else {})
        belief = beliefs.Belief(colours)
        belief.observe(sensed, info, step.index)
    target = belief.target(entity, point)
    if target is None:
        return GraspPlan(problem=f"no believed part of {describe_part(entity)}'s colour at "
                                 "the perceived point: nothing to grasp across")
    solids = beliefs.solids(belief.parts)
    index = belief.parts.index(target)
    others = [s for k, s in enumerate(solids) if k != index]
    around = grasps.obstacles(others, depth_cloud(sensed, step, solids[index].centre),
                              solids[index])
    return GraspPlan(candidates=grasps.candidates(solids[index], around, info.jaw, info),
                     target=target.record())


def depth_cloud(sensed: Sensed, step: Step, near: tuple[float, float]) -> np.ndarray:
    """Points (base x, y, height above the table) of the depth image standing on the table
    within CLOUD_RADIUS_M of `near`; the robot (high above everything) left out."""
    cleaned = clean_heights(sensed.heights)
    standing = (cleaned.h > CLOUD_MIN_M) & (cleaned.h < ROBOT_M) & ~cleaned.missing
    vs, us = np.nonzero(standing)
    if len(us) == 0:
        return np.zeros((0, 3))
    pick = np.linspace(0, len(us) - 1, min(CLOUD_PX, len(us))).astype(int)
    pixels = np.stack([us[pick], vs[pick]], axis=1).astype(float)
    xy = base_xy(pixels, sensed.frame, step.info, sensed.pose)
    cloud = np.column_stack([xy, cleaned.h[vs[pick], us[pick]]])
    keep = np.isfinite(cloud).all(axis=1)
    keep &= np.hypot(cloud[:, 0] - near[0], cloud[:, 1] - near[1]) <= CLOUD_RADIUS_M
    return cloud[keep]


def grasp_grips(plan: GraspPlan, step: Step, refined: tuple[float, float],
                point: tuple[float, float, float]) -> Iterator[Grip]:
    """The feasible grasps as grips to try in turn: at the grasp's centre and the perceived
    surface's height (seen at the perceived pixel), with the grasp the action module is
    given."""
    table_z = step.info.table_z or 0.0
    for candidate in plan.feasible():
        x, y = candidate.centre
        yield Grip(pixel=refined, point=(x, y, point[2]), offset=(0.0, 0.0),
                   offset_m=(0.0, 0.0), source="grasp", grasp=candidate.grasp(table_z),
                   candidate=candidate.record())
