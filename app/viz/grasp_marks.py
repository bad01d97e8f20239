"""The jaws' grasps of a job in the 3D view (under the Keypoints layer): for each step whose
outcome holds a grasp plan, the closing line of every candidate the scoring kept (green) and
refused (red) at its fingertip height, the grasp the action carried (bright, labelled with its
width), and a label counting the refused candidates by reason."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np
import viser

from app.store.tables import Step

ROOT = "/job/keypoints/grasps"  # under the Keypoints layer: its checkbox shows and hides them
FEASIBLE_RGB = (40, 170, 60)
REFUSED_RGB = (210, 50, 40)
CHOSEN_RGB = (255, 200, 0)


def closing_line(template: Any, centre: tuple[float, float], yaw: float, width: float,
                 z_base: float) -> np.ndarray:
    """The segment (2, 3) in the world across the jaws: the part's width along yaw, base frame
    centre and height."""
    dx, dy = 0.5 * width * math.cos(yaw), 0.5 * width * math.sin(yaw)
    ends = [(centre[0] - dx, centre[1] - dy, z_base), (centre[0] + dx, centre[1] + dy, z_base)]
    return np.array([template.to_world(e) for e in ends], dtype=np.float32)


def plan_lines(template: Any, plan: dict[str, Any]) -> dict[str, np.ndarray]:
    """The closing lines (N, 2, 3) of a step's feasible and refused candidates (world)."""
    table_z = float(template.to_base((0.0, 0.0, 0.0))[2])  # the table top, base frame
    out = {}
    for kind in ("feasible", "refused"):
        lines = [closing_line(template, c["centre"], c["yaw"], c["width_m"],
                              table_z + c["tips_m"]) for c in plan.get(kind) or []]
        out[kind] = np.array(lines, dtype=np.float32).reshape(-1, 2, 3)
    return out


def draw_grasps(scene: viser.SceneApi, template: Any, steps: list[Step],
                drawn: set[int]) -> None:
    """The grasp marks of each step with a grasp plan not in `drawn` (which it adds to)."""
    for step in steps:
        plan = (step.outcome or {}).get("grasps")
        if not plan or step.index in drawn:
            continue
        drawn.add(step.index)
        name, lines_of = f"{ROOT}/s{step.index}", plan_lines(template, plan)
        for kind, rgb in (("feasible", FEASIBLE_RGB), ("refused", REFUSED_RGB)):
            lines = lines_of[kind]
            if len(lines):
                scene.add_line_segments(f"{name}/{kind}", points=lines, colors=rgb,
                                        thickness=0.002)
        grasp = (step.action or {}).get("grasp")
        if grasp and step.action and step.action.get("move_from"):
            x, y, _ = step.action["move_from"]
            line = closing_line(template, (x, y), grasp["yaw"], grasp["width"], grasp["z"])
            scene.add_line_segments(f"{name}/chosen", points=line[None], colors=CHOSEN_RGB,
                                    thickness=0.006)
            scene.add_label(f"{name}/chosen/label", f"{step.index + 1}. grasp "
                            f"{grasp['width'] * 100:.1f} cm across",
                            position=tuple(float(v) for v in line[1]))
        reasons = Counter(c.get("reason") or "refused" for c in plan.get("refused") or [])
        if reasons:
            where = lines_of["refused"].reshape(-1, 3).mean(axis=0)
            scene.add_label(f"{name}/refused/label", f"{step.index + 1}. refused: " + ", ".join(
                f"{reason} x{n}" for reason, n in reasons.most_common()),
                position=tuple(float(v) for v in where + np.array([0.0, 0.0, 0.05])))
