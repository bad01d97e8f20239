"""Robot templates: list, read, and upload a new robot (dry-run in a scratch pybullet world).

An upload is stored in the database (template, URDF and its files as blobs), so the workers of
every host that share the store can run it; the built-in templates stay files in
robot_templates/. A description package is unpacked and rewritten by app/sim/robot_package.py."""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, File, Query, Response, UploadFile
from fastapi import Path as PathParam
from starlette.concurrency import run_in_threadpool

from app.api.deps import DbDep, SettingsDep
from app.api.schemas import error_responses
from app.errors import ActFlexError, BadInput, Conflict, NotFound, TooLarge
from app.jobs.intake import use_store_robots
from app.sim import validate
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
from app.sim.robot_package import read_package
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


@router.post("", status_code=201,
             responses={200: {"description": "dry run: the report; nothing was stored"},
                        **error_responses(409, 413, 422)})
async def upload_robot(settings: SettingsDep, db: DbDep, response: Response,
                       template: UploadFile = File(..., description="template, YAML or JSON"),
                       urdf: UploadFile | None = File(None, description="the robot's URDF"),
                       meshes: list[UploadFile] | None = File(
                           None, description="files the URDF refers to (meshes), each "
                           "named by its path relative to the URDF, e.g. meshes/link0.obj"),
                       package: UploadFile | None = File(
                           None, description="instead of urdf and meshes: a zip, tar, tar.gz "
                           "or tar.xz of the robot's description package(s); the template's "
                           "urdf names the URDF or .xacro file in it by its path from the "
                           "archive root, e.g. ur_description/urdf/ur5.urdf"),
                       dry_run: bool = Query(False, description="validate and report, store "
                                             "nothing (200)"),
                       ) -> dict:
    """Add a robot once its dry run passes (201), or only report the dry run (`dry_run=true`,
    200): `{"name", "stored", "validation": the report of app.sim.validate.dry_run,
    "template"}`. A failed check stores nothing: 422 listing each one's detail and suggestion.

    The URDF comes one of three ways: none uploaded (the template's `urdf` names one of the
    robot library, robot_templates/urdf/ or pybullet_data; any other path is refused with one
    message, whether a file is there or not); a `urdf` with its `meshes` (stored as
    `<name>.urdf`); or a `package` archive (the template's `urdf` is kept as written; see
    app/sim/robot_package.py for what it may hold). A taken name is a 409, except in a dry run,
    whose report has it as the failed check `name_free`, so that one call shows everything.
    Input that cannot be checked at all (unreadable archive, missing mesh) is a 422 either way.
    Template, URDF and meshes are stored in the database, so the workers of every host that
    shares it can run the robot."""
    parsed = _parse(await _read(template, settings.max_urdf_bytes))
    if package is not None:
        if urdf is not None or meshes:
            raise BadInput("upload either a package or a urdf with its meshes, not both: with "
                           "a package the template's urdf names the file inside it")
        archive = await _read(package, min(settings.max_upload_bytes,
                                           settings.max_robot_package_bytes))
        upload = await run_in_threadpool(_from_package, parsed, archive, package.filename or "",
                                         settings.max_robot_package_bytes)
    else:
        urdf_bytes = await _read(urdf, settings.max_urdf_bytes) if urdf is not None else None
        if urdf_bytes is not None:
            check_uploaded_urdf(urdf_bytes)
        files = await _read_meshes(meshes or [], settings.max_urdf_bytes, urdf_bytes)
        stored_as = f"{parsed.name}.urdf" if urdf_bytes is not None else parsed.urdf
        upload = _Upload(urdf_bytes, files, stored_as)
    result = await run_in_threadpool(_validate_and_store, db, parsed, upload, dry_run)
    if dry_run:
        response.status_code = 200
    return result


@dataclass
class _Upload:
    """Where a template's URDF comes from: uploaded bytes and the files they refer to, or
    (urdf None) the robot library; `stored_as` is the template's urdf as stored."""

    urdf: bytes | None
    files: dict[str, bytes]
    stored_as: str


def _parse(text: bytes) -> RobotTemplate:
    try:
        return parse_template(text.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise BadInput("the template is not UTF-8 text") from exc


def _from_package(template: RobotTemplate, archive: bytes, filename: str,
                  max_bytes: int) -> _Upload:
    """The URDF the template names in the archive, rewritten, and exactly the files it uses."""
    found = read_package(archive, template.urdf, max_bytes=max_bytes, archive_name=filename)
    return _Upload(found.urdf, found.files, template.urdf)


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


def _validate_and_store(db: Database, template: RobotTemplate, upload: _Upload,
                        dry: bool) -> dict:
    """Dry-run the template with its URDF in a scratch directory; store it unless `dry`, and
    only if every check passed."""
    use_store_robots(db)
    taken = template.name in {t.name for t in list_templates()}
    if taken and not dry:
        raise Conflict(f"a robot named {template.name!r} exists already")
    if upload.urdf is None:
        require_library_urdf(template)
    if f"{template.name}.urdf" in upload.files:
        raise BadInput(f"a mesh may not be named {template.name}.urdf, the URDF's own name")
    report = _report(template, upload)
    report["checks"].insert(0, _name_check(template.name, taken))
    report["ok"] = report["ok"] and not taken
    stored = template.model_copy(update={"urdf": upload.stored_as})
    answer = {"name": template.name, "stored": False, "validation": report,
              "template": stored.model_dump()}
    if dry:
        return answer
    if not report["ok"]:
        raise BadInput(validate.failure_summary(report))  # each failed check and its advice
    stored_robots.save_robot(db, template.name, stored.model_dump(mode="json"), upload.urdf,
                             upload.files)
    return {**answer, "stored": True}


def _report(template: RobotTemplate, upload: _Upload) -> dict:
    """The dry run's report, with server paths shown as the names the uploader gave."""
    with tempfile.TemporaryDirectory() as scratch:
        checked = template
        names = {str(root.resolve()) + os.sep: "" for root in library_roots()}
        if upload.urdf is not None:
            staged = Path(scratch) / f"{template.name}.urdf"
            staged.write_bytes(upload.urdf)
            for name, data in upload.files.items():  # next to the URDF, as it names them
                (Path(scratch) / name).parent.mkdir(parents=True, exist_ok=True)
                (Path(scratch) / name).write_bytes(data)
            checked = template.model_copy(update={"urdf": str(staged)})
            names = {str(staged): upload.stored_as, scratch: "upload", **names}
        try:
            return _public(validate.dry_run(checked), names)
        except ActFlexError as exc:  # whatever failed, the template is what is wrong
            raise BadInput(_without(str(exc), names)) from None


def _name_check(name: str, taken: bool) -> dict:
    """The check a dry run adds: is the name still free?"""
    return {"name": "name_free", "ok": not taken,
            "detail": f"a robot named {name!r} exists already" if taken else
            f"no robot is named {name!r} yet",
            "suggestion": "choose another name" if taken else None, "data": {}}


def _public(value: Any, names: dict[str, str]) -> Any:
    """A report (dicts, lists, strings) with each server path in `names` replaced."""
    if isinstance(value, str):
        return _without(value, names)
    if isinstance(value, dict):
        return {key: _public(item, names) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_public(item, names) for item in value]
    return value


def _without(text: str, names: dict[str, str]) -> str:
    """`text` with each server path in `names` replaced by its public name."""
    for path, name in names.items():
        text = text.replace(path, name)
    return text


def _summary(t: RobotTemplate) -> dict:
    return {"name": t.name, "urdf": t.urdf, "primitives": t.primitives, "reach": t.reach,
            "card": t.card}
