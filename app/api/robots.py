"""Robot templates: list, read, and upload a new robot (validated in a scratch pybullet client).

An upload is stored in the database (template, URDF as a blob), so the workers of every host
that share the store can run it; the built-in templates stay files in robot_templates/."""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, File, UploadFile
from fastapi import Path as PathParam
from starlette.concurrency import run_in_threadpool

from app.api.deps import DbDep, SettingsDep
from app.api.schemas import error_responses
from app.errors import ActFlexError, BadInput, Conflict, NotFound, TooLarge
from app.jobs.intake import use_store_robots
from app.sim.robot import (
    FILENAME_ATTR,
    RobotTemplate,
    check_uploaded_urdf,
    library_roots,
    list_templates,
    load_template,
    parse_template,
    require_library_urdf,
)
from app.sim.validate import validate_template
from app.store import robots as stored_robots
from app.store.db import Database

router = APIRouter(prefix="/robots", tags=["robots"])


@router.get("")
def list_robots(db: DbDep) -> list[dict]:
    """Every robot template, summarised."""
    use_store_robots(db)
    return [_summary(t) for t in list_templates()]


@router.get("/{name}", responses=error_responses(404, 422))
def get_robot(name: Annotated[str, PathParam(examples=["panda"])], db: DbDep) -> dict:
    """One robot template in full."""
    use_store_robots(db)
    names = [t.name for t in list_templates()]
    if name not in names:
        raise NotFound(f"unknown robot {name!r}; available: {', '.join(names)}")
    return load_template(name).model_dump()


@router.post("", status_code=201, responses=error_responses(409, 422))
async def upload_robot(settings: SettingsDep, db: DbDep,
                       template: UploadFile = File(..., description="template, YAML or JSON"),
                       urdf: UploadFile | None = File(None, description="the robot's URDF"),
                       meshes: list[UploadFile] | None = File(
                           None, description="files the URDF refers to (meshes), each "
                           "named by its path relative to the URDF, e.g. meshes/link0.obj"),
                       ) -> dict:
    """Add a robot: 422 with the reason when the template or its URDF fails validation.

    Without an uploaded URDF the template's `urdf` must name one of the robot library
    (robot_templates/urdf/, pybullet_data); any other path is refused with one message,
    whether a file is there or not. Template, URDF and meshes are stored in the database,
    so the workers of every host that shares it can run the robot."""
    text = await _read(template, settings.max_urdf_bytes)
    urdf_bytes = await _read(urdf, settings.max_urdf_bytes) if urdf is not None else None
    files = await _read_meshes(meshes or [], settings.max_urdf_bytes, urdf_bytes)
    try:
        parsed = parse_template(text.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise BadInput("the template is not UTF-8 text") from exc
    return await run_in_threadpool(_validate_and_store, db, parsed, urdf_bytes, files)


MESH_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*(/[A-Za-z0-9_][A-Za-z0-9_.-]*){0,3}$")


async def _read_meshes(uploads: list[UploadFile], limit: int,
                       urdf: bytes | None) -> dict[str, bytes]:
    """The mesh files by their path relative to the URDF: only with an uploaded URDF, only
    files it names, plain relative paths, `limit` bytes in all."""
    files: dict[str, bytes] = {}
    if not uploads:
        return files
    if urdf is None:
        raise BadInput("meshes come with the URDF that refers to them; upload the urdf too")
    named = {m.group(2).decode("utf-8", "replace").strip()
             for m in FILENAME_ATTR.finditer(urdf)}
    total = 0
    for upload in uploads:
        name = upload.filename or ""
        if not MESH_NAME.match(name) or ".." in name.split("/"):
            raise BadInput(f"a mesh is named by a relative path such as meshes/link0.obj, "
                           f"got {name[:80]!r}")
        if name not in named:
            raise BadInput(f"the URDF does not refer to {name!r}")
        data = await _read(upload, limit - total)
        total += len(data)
        files[name] = data
    return files


async def _read(upload: UploadFile, limit: int) -> bytes:
    data = await upload.read(limit + 1)
    if len(data) > limit:
        raise TooLarge(f"{upload.filename or 'upload'} is larger than {limit} bytes")
    return data


def _validate_and_store(db: Database, template: RobotTemplate, urdf_bytes: bytes | None,
                        files: dict[str, bytes] | None = None) -> dict:
    """Validate with the URDF in a scratch directory; store both only if every check passes."""
    use_store_robots(db)
    if template.name in {t.name for t in list_templates()}:
        raise Conflict(f"a robot named {template.name!r} exists already")
    if urdf_bytes is None:
        require_library_urdf(template)
    else:
        check_uploaded_urdf(urdf_bytes)
    if f"{template.name}.urdf" in (files or {}):
        raise BadInput(f"a mesh may not be named {template.name}.urdf, the URDF's own name")
    with tempfile.TemporaryDirectory() as scratch:
        checked, public = template, template.urdf
        # Server paths in messages and the report read as the names the uploader gave.
        names = {str(root.resolve()) + os.sep: "" for root in library_roots()}
        if urdf_bytes is not None:
            staged = Path(scratch) / f"{template.name}.urdf"
            staged.write_bytes(urdf_bytes)
            for name, data in (files or {}).items():  # next to the URDF, as it names them
                (Path(scratch) / name).parent.mkdir(parents=True, exist_ok=True)
                (Path(scratch) / name).write_bytes(data)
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
    stored_robots.save_robot(db, template.name, template.model_dump(mode="json"), urdf_bytes,
                             files)
    return {"name": template.name, "validation": report, "template": template.model_dump()}


def _without(text: str, names: dict[str, str]) -> str:
    """`text` with each server path in `names` replaced by its public name."""
    for path, name in names.items():
        text = text.replace(path, name)
    return text


def _summary(t: RobotTemplate) -> dict:
    return {"name": t.name, "urdf": t.urdf, "primitives": t.primitives, "reach": t.reach,
            "card": t.card}
