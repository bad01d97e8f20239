"""Products (scenes): the built-in ones and uploaded specs, and their exploded-view drawings."""

from __future__ import annotations

from functools import lru_cache
from typing import Annotated, Any

from fastapi import APIRouter, Body, Path, Response
from starlette.concurrency import run_in_threadpool

from app.api.answers import ScenePublic
from app.api.deps import DbDep
from app.api.schemas import error_responses
from app.jobs.intake import add_product, find_product, scene_names
from app.sim.cad import cad_ground_truth, render_exploded
from app.sim.products import PRODUCTS, ProductSpec

router = APIRouter(prefix="/scenes", tags=["scenes"])
SceneName = Annotated[str, Path(description="a product's name", examples=["SB"])]


def _public(p: ProductSpec) -> dict[str, Any]:
    truth = cad_ground_truth(p)
    return {"name": p.name, "title": p.title, "task": p.task,
            "builtin": p.name in PRODUCTS, "parts": [part.model_dump() for part in p.parts],
            "base": p.base.id, "order": p.removal_order(),
            "ground_truth": {"components": truth["components"], "colors": truth["colors"],
                             "order": truth["order"]}}


@lru_cache(maxsize=32)
def _drawing(spec_json: str) -> bytes:
    return render_exploded(ProductSpec.model_validate_json(spec_json))


@router.get("", response_model=list[ScenePublic])
def list_scenes(db: DbDep) -> list[dict[str, Any]]:
    """Every product with its parts and ground-truth removal order."""
    return [_public(find_product(db, name)) for name in scene_names(db)]


@router.post("", status_code=201, response_model=ScenePublic,
             responses=error_responses(409, 422))
def create_scene(db: DbDep, spec: dict[str, Any] = Body(..., examples=[{
        "name": "BOX", "title": "A lid on a case", "task": "Disassemble the box",
        "parts": [{"id": "case", "name": "case", "type": "case", "color": "gray",
                   "size": [0.3, 0.2, 0.06], "position": [0, 0, 0.03]},
                  {"id": "lid", "name": "lid", "type": "lid", "color": "blue",
                   "size": [0.26, 0.16, 0.015], "position": [0, 0, 0.0675],
                   "rests_on": ["case"]}]}])) -> dict[str, Any]:
    """Add a product spec: 422 unless its parts fit and nothing floats; 409 if the name exists."""
    return _public(add_product(db, spec))


@router.get("/{name}", response_model=ScenePublic, responses=error_responses(404, 422))
def get_scene(db: DbDep, name: SceneName) -> dict[str, Any]:
    """One product's spec, parts and ground-truth removal order (components top first)."""
    return _public(find_product(db, name))


@router.get("/{name}/cad", response_class=Response, responses={
    200: {"description": "the drawing", "content": {"image/png": {}}},
    **error_responses(404, 422)})
async def get_cad(db: DbDep, name: SceneName) -> Response:
    """The product's exploded-view drawing as PNG, ready to upload as a job's cad_image."""
    spec = find_product(db, name)
    png = await run_in_threadpool(_drawing, spec.model_dump_json())
    return Response(png, media_type="image/png")
