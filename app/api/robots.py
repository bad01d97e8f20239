"""Robot templates: list, read, and upload a new robot (validated in a scratch pybullet client)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Annotated

import yaml
from fastapi import APIRouter, File, UploadFile
from fastapi import Path as PathParam
from starlette.concurrency import run_in_threadpool

from app.api.deps import SettingsDep
from app.api.schemas import error_responses
from app.config import Settings
from app.errors import ActFlexError, BadInput, Conflict, NotFound, TooLarge
from app.sim.robot import (
    TEMPLATES_DIR,
    RobotTemplate,
    check_uploaded_urdf,
    library_roots,
    list_templates,
    load_template,
    parse_template,
    require_library_urdf,
)
from app.sim.validate import validate_template

router = APIRouter(prefix="/robots", tags=["robots"])


@router.get("")
def list_robots() -> list[dict]:
    """Every robot template, summarised."""
    return [_summary(t) for t in list_templates()]


@router.get("/{name}", responses=error_responses(404, 422))
def get_robot(name: Annotated[str, PathParam(examples=["panda"])]) -> dict:
    """One robot template in full."""
    names = [t.name for t in list_templates()]
    if name not in names:
        raise NotFound(f"unknown robot {name!r}; available: {', '.join(names)}")
    return load_template(name).model_dump()


@router.post("", status_code=201, responses=error_responses(409, 422))
async def upload_robot(settings: SettingsDep,
                       template: UploadFile = File(..., description="template, YAML or JSON"),
                       urdf: UploadFile | None = File(None, description="the robot's URDF"),
                       ) -> dict:
    """Add a robot: 422 with the reason when the template or its URDF fails validation.

    Without an uploaded URDF the template's `urdf` must name one of the robot library
    (robot_templates/urdf/, pybullet_data); any other path is refused with one message,
    whether a file is there or not."""
    text = await _read(template, settings.max_urdf_bytes)
    urdf_bytes = await _read(urdf, settings.max_urdf_bytes) if urdf is not None else None
    try:
        parsed = parse_template(text.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise BadInput("the template is not UTF-8 text") from exc
    return await run_in_threadpool(_validate_and_store, settings, parsed, urdf_bytes)


async def _read(upload: UploadFile, limit: int) -> bytes:
    data = await upload.read(limit + 1)
    if len(data) > limit:
        raise TooLarge(f"{upload.filename or 'upload'} is larger than {limit} bytes")
    return data


def _validate_and_store(settings: Settings, template: RobotTemplate,
                        urdf_bytes: bytes | None) -> dict:
    """Validate with the URDF in a scratch directory; store both only if every check passes."""
    if template.name in {t.name for t in list_templates()}:
        raise Conflict(f"a robot named {template.name!r} exists already")
    target = Path(settings.robot_dir).resolve() if settings.robot_dir else TEMPLATES_DIR
    if urdf_bytes is None:
        require_library_urdf(template)
    else:
        check_uploaded_urdf(urdf_bytes)
    with tempfile.TemporaryDirectory() as scratch:
        checked, public = template, template.urdf
        # Server paths in messages and the report read as the names the uploader gave.
        names = {str(root.resolve()) + os.sep: "" for root in library_roots()}
        if urdf_bytes is not None:
            staged = Path(scratch) / f"{template.name}.urdf"
            staged.write_bytes(urdf_bytes)
            checked = template.model_copy(update={"urdf": str(staged)})
            public = staged.name  # the name it is stored under
            names = {str(staged): public, scratch: "upload", **names}
        try:
            report = validate_template(checked)
        except ActFlexError as exc:  # whatever failed, the template is what is wrong
            raise BadInput(_without(str(exc), names)) from None
        report["urdf"] = public
        if urdf_bytes is not None:
            template = template.model_copy(update={"urdf": f"{template.name}.urdf"})
            _write_atomic(target / "urdf" / f"{template.name}.urdf", urdf_bytes)
    body = yaml.safe_dump(template.model_dump(mode="json"), sort_keys=False)
    _write_atomic(target / f"{template.name}.yaml", body.encode())
    return {"name": template.name, "validation": report, "template": template.model_dump()}


def _without(text: str, names: dict[str, str]) -> str:
    """`text` with each server path in `names` replaced by its public name."""
    for path, name in names.items():
        text = text.replace(path, name)
    return text


def _write_atomic(path: Path, data: bytes) -> None:
    """Write via a temporary file and rename, so a reader never sees half a template."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".part")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def _summary(t: RobotTemplate) -> dict:
    return {"name": t.name, "urdf": t.urdf, "primitives": t.primitives, "reach": t.reach,
            "card": t.card}
