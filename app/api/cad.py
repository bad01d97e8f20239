"""Drawing decoding on its own (module 2), synchronously, for evaluating decoders."""

from __future__ import annotations

from fastapi import APIRouter, File, Form, UploadFile
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from app.api.deps import SettingsDep
from app.errors import DecodeFailed
from app.jobs.intake import check_image
from app.llm.symbolic.goal import decode_drawing
from app.pipeline.schemas import Plan

router = APIRouter(prefix="/cad", tags=["cad"])


@router.post("/decode", response_model=Plan)
async def decode(settings: SettingsDep,
                 image: UploadFile = File(..., description="PNG or JPEG exploded-view drawing"),
                 task: str = Form("Disassemble the product", description="the one-sentence task"),
                 ) -> Plan | JSONResponse:
    """The goal module's plan (components, colours, steps) for one drawing; nothing is stored."""
    data = await image.read()
    check_image(data, settings)  # 413/415 exactly as a job upload would get them
    try:
        plan = await run_in_threadpool(decode_drawing, data, task)
    except DecodeFailed as exc:  # a readable image with nothing to remove: the input's fault
        return JSONResponse({"detail": str(exc), "reason": exc.reason}, status_code=422)
    return Plan(**plan)
