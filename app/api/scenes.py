"""Products (scenes) and their exploded-view drawings."""

from __future__ import annotations

from functools import lru_cache

from fastapi import APIRouter, Response

from app.errors import NotFound
from app.sim.cad import render_exploded
from app.sim.products import PRODUCTS, ProductSpec

router = APIRouter(prefix="/scenes", tags=["scenes"])


def _product(name: str) -> ProductSpec:
    if name not in PRODUCTS:
        raise NotFound(f"unknown scene {name!r}; available: {', '.join(PRODUCTS)}")
    return PRODUCTS[name]


@lru_cache(maxsize=32)
def _drawing(name: str) -> bytes:
    return render_exploded(PRODUCTS[name])


@router.get("")
def list_scenes() -> list[dict]:
    """Every product with its parts and ground-truth removal order."""
    return [{"name": p.name, "title": p.title, "parts": [part.model_dump() for part in p.parts],
             "order": p.removal_order()} for p in PRODUCTS.values()]


@router.get("/{name}")
def get_scene(name: str) -> dict:
    """One product's spec, parts and ground-truth removal order."""
    p = _product(name)
    return {"name": p.name, "title": p.title, "parts": [part.model_dump() for part in p.parts],
            "order": p.removal_order()}


@router.get("/{name}/cad", response_class=Response)
def get_cad(name: str) -> Response:
    """The product's exploded-view drawing as PNG, ready to upload as a job's cad_image."""
    _product(name)
    return Response(_drawing(name), media_type="image/png")
