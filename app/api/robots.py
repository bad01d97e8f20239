"""Robot templates."""

from __future__ import annotations

from fastapi import APIRouter

from app.errors import NotFound
from app.sim.robot import list_templates, load_template

router = APIRouter(prefix="/robots", tags=["robots"])


@router.get("")
def list_robots() -> list[dict]:
    """Every robot template, summarised."""
    return [_summary(name) for name in list_templates()]


@router.get("/{name}")
def get_robot(name: str) -> dict:
    """One robot template in full."""
    if name not in list_templates():
        raise NotFound(f"unknown robot {name!r}; available: {', '.join(list_templates())}")
    return load_template(name).model_dump()


def _summary(name: str) -> dict:
    t = load_template(name)
    return {"name": t.name, "urdf": t.urdf, "primitives": t.primitives, "reach": t.reach,
            "card": t.card}
