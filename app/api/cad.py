"""Drawing decoding on its own (module 2), synchronously, for evaluating decoders and models."""

from __future__ import annotations

from fastapi import APIRouter, File, Form, Request, UploadFile
from starlette.concurrency import run_in_threadpool

from app.api.deps import RegistryDep, SettingsDep
from app.api.schemas import error_responses
from app.jobs.intake import check_image
from app.pipeline.schemas import Plan

router = APIRouter(prefix="/cad", tags=["cad"])


@router.post("/decode", response_model=Plan,
             responses=error_responses(413, 415, 422, 502, 503))
async def decode(request: Request, settings: SettingsDep, registry: RegistryDep,
                 image: UploadFile = File(..., description="PNG or JPEG exploded-view drawing"),
                 task: str = Form("Disassemble the product", description="the one-sentence task"),
                 model: str | None = Form(None, description="model id for the goal module, e.g. "
                                          "ollama:qwen2.5vl:7b (default: the server's)"),
                 ) -> Plan:
    """The goal module's plan (components, colours, steps) for one drawing; nothing is stored.
    A drawing the decoder finds no parts in (or a model whose answers all fail) is a 422. It
    is decoded in a child process with a memory cap (413 when it needs more); 503 with
    Retry-After while every decode place is taken."""
    data = await image.read()
    # 413/415 exactly as a job upload would get them; off the event loop (a large PNG's
    # stream check takes a fraction of a second)
    await run_in_threadpool(check_image, data, settings)
    model_id = (model or "").strip() or settings.default_models.get("goal",
                                                                    settings.default_model)
    registry.resolve(model_id)  # an unknown provider is a 422 naming the known ones
    return await request.app.state.decodes.decode(data, task, model_id)
