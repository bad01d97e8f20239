"""Robot templates."""

from __future__ import annotations

from fastapi import APIRouter

from app.errors import NotFound
from app.sim.robot import RobotTemplate, list_templates, load_template

router = APIRouter(prefix="/robots", tags=["robots"])


@router.get("")
def list_robots() -> list[dict]:
    """Every robot template, summarised."""
    return [_summary(t) for t in list_templates()]


@router.get("/{name}")
def get_robot(name: str) -> dict:
    """One robot template in full."""
    names = [t.name for t in list_templates()]
    if name not in names:
        raise NotFound(f"unknown robot {name!r}; available: {', '.join(names)}")
    return load_template(name).model_dump()


def _summary(t: RobotTemplate) -> dict:
    return {"name": t.name, "urdf": t.urdf, "primitives": t.primitives, "reach": t.reach,
            "card": t.card}
