"""Robot templates: list, read, and upload a new robot (dry-run in a scratch pybullet world).

An upload is stored in the database (template, URDF and its files as blobs), so the workers of
every host that share the store can run it; the built-in templates stay files in
robot_templates/. A description package is unpacked and rewritten by app/sim/robot_package.py.

A dry run (app.sim.validate.dry_run) runs in a child process of its own: pybullet holds the
GIL for the 10-20 s it takes, and in this process it would stall every other request and
event stream. `GET /robots/{name}/validation` keeps each report it computed, by template."""

from __future__ import annotations

import json
import os
import tempfile
from collections import OrderedDict
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, File, Query, Request, Response, UploadFile
from fastapi import Path as PathParam
from starlette.concurrency import run_in_threadpool

from app.api.access import actor
from app.api.answers import RobotReport, RobotSummary, RobotUploaded
from app.api.deps import DbDep, RobotsDep, SettingsDep
from app.api.dry_runs import (
    MAX_DRY_RUNS,
    cached_report,
    dry_run_elsewhere,
    kept,
    remember_workspace,
    running,
)
from app.api.robot_help import FIELD_HELP
from app.api.robot_uploads import (
    Upload,
    from_package,
    parse_upload,
    read_limited,
    read_meshes,
    stage,
    with_contacts,
)
from app.api.schemas import error_responses
from app.errors import ActFlexError, BadInput, Busy, Conflict, Forbidden, NotFound
from app.sim import validate
from app.sim.robot import (
    RobotLibrary,
    RobotTemplate,
    check_uploaded_urdf,
)
from app.sim.robot_tools import what_it_holds
from app.sim.robot_urdf import resolve
from app.sim.validate_adjust import with_change
from app.store import robots as stored_robots
from app.store.db import Database

router = APIRouter(prefix="/robots", tags=["robots"])


@router.get("", response_model=list[RobotSummary])
def list_robots(robots: RobotsDep) -> list[dict[str, Any]]:
    """Every robot template, summarised."""
    return [_summary(t) for t in robots.templates()]


@router.get("/{name}", response_model=RobotTemplate, responses=error_responses(404, 422))
def get_robot(name: Annotated[str, PathParam(examples=["panda"])],
              robots: RobotsDep) -> dict[str, Any]:
    """One robot template in full."""
    return _known_template(robots, name).model_dump()


@router.get("/{name}/validation", response_model=RobotReport,
            responses=error_responses(403, 404, 422, 503))
async def robot_validation(name: str, request: Request, robots: RobotsDep,
                           settings: SettingsDep,
                           quick: bool = Query(False, description="one placement per product "
                                               "instead of every corner of the grid: a few "
                                               "seconds instead of 10-20"),
                           ) -> dict[str, Any]:
    """The dry-run report of a robot that exists (built in or uploaded): `{"name",
    "validation": the report of app.sim.validate.dry_run, "template", "fields": what each
    template field means}`. Computed in a child process on the first request and kept for
    the same template afterwards; the answer names files as the template does. A report
    not computed yet needs an admin's key (a dry run takes a core for up to a minute), and a
    robot has one dry run at a time (503 with Retry-After while another of it runs)."""
    template = await run_in_threadpool(_known_template, robots, name)
    key = (name, json.dumps(template.model_dump(mode="json"), sort_keys=True), quick)
    if key not in kept and key not in running:
        caller = actor(request)
        if caller is not None and not caller.admin:
            raise Forbidden(f"the dry run of {name!r} is not computed yet and starting one "
                            "takes an admin's key (a kept report is open to every key)")
        others = [k for k in running if k[0] == name]
        if others or len(running) >= MAX_DRY_RUNS:
            raise Busy(f"{'a dry run of ' + repr(name) if others else 'the most dry runs'} "
                       "is running; try again when it is done", retry_after_s=15)
    placements = _quick_placements(template) if quick else None
    report = await cached_report(key, lambda: _existing_report(
        template, placements, settings.robot_dry_run_timeout_s))
    remember_workspace(name, report)
    return {"name": name, "validation": report, "template": template.model_dump(),
            "fields": FIELD_HELP}


def _known_template(robots: RobotLibrary, name: str) -> RobotTemplate:
    """The template called `name`; NotFound lists the names there are."""
    names = [t.name for t in robots.templates()]
    if name not in names:
        raise NotFound(f"unknown robot {name!r}; available: {', '.join(names)}")
    return robots.load(name)


@router.post("", status_code=201, response_model=RobotUploaded,
             responses={200: {"description": "dry run: the report; nothing was stored"},
                        **error_responses(409, 413, 422)})
async def upload_robot(settings: SettingsDep, db: DbDep, robots: RobotsDep, response: Response,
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
                       ) -> dict[str, Any]:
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
    shares it can run the robot. The answer's `fields` says what each template field means.
    A dry run longer than ACTFLEX_ROBOT_DRY_RUN_TIMEOUT_S is stopped: 422, reason
    `dry_run_timeout`."""
    parsed = parse_upload(await read_limited(template, settings.max_urdf_bytes))
    if package is not None:
        if urdf is not None or meshes:
            raise BadInput("upload either a package or a urdf with its meshes, not both: with "
                           "a package the template's urdf names the file inside it")
        archive = await read_limited(package, min(settings.max_upload_bytes,
                                           settings.max_robot_package_bytes))
        upload = await run_in_threadpool(from_package, parsed, archive, package.filename or "",
                                         settings.max_robot_package_bytes)
    else:
        urdf_bytes = await read_limited(urdf, settings.max_urdf_bytes) if urdf is not None else None
        if urdf_bytes is not None:
            check_uploaded_urdf(urdf_bytes)
        files = await read_meshes(meshes or [], settings.max_urdf_bytes, urdf_bytes)
        stored_as = f"{parsed.name}.urdf" if urdf_bytes is not None else parsed.urdf
        upload = Upload(urdf_bytes, files, stored_as)
    parsed = with_contacts(parsed, upload)
    taken = await run_in_threadpool(_check_upload, robots, parsed, upload, dry_run)
    placements = _quick_placements(parsed) if settings.robot_dry_run == "quick" else None
    report = await _upload_report(parsed, upload, placements, settings.robot_dry_run_timeout_s)
    result = await run_in_threadpool(_answer_upload, db, parsed, upload, report, taken, dry_run)
    if dry_run:
        response.status_code = 200
    return result


def _check_upload(robots: RobotLibrary, template: RobotTemplate, upload: Upload,
                  dry: bool) -> bool:
    """Refuse what cannot be dry-run or stored at all; whether the name is taken already."""
    taken = template.name in {t.name for t in robots.templates()}
    if taken and not dry:
        raise Conflict(f"a robot named {template.name!r} exists already")
    if upload.urdf is None:
        robots.require_urdf(template)
    if f"{template.name}.urdf" in upload.files:
        raise BadInput(f"a mesh may not be named {template.name}.urdf, the URDF's own name")
    return taken


# The advice each robot name's last dry run gave (this process), so that advice given again
# after the template changed says so instead of reading as new.
_last_advice: OrderedDict[str, tuple[str, set[str]]] = OrderedDict()
MAX_ADVICE_KEPT = 64


def _mark_repeated(template: RobotTemplate, report: dict) -> None:
    """Mark each piece of advice the last dry run of the same name gave too, for a template
    that changed since: `repeated` true and a sentence saying so."""
    key = json.dumps(template.model_dump(mode="json"), sort_keys=True)
    before = _last_advice.get(template.name)
    given = {a["suggestion"] for a in report.get("advice", [])}
    for item in report.get("advice", []):
        item["repeated"] = bool(before and before[0] != key and item["suggestion"] in before[1])
        if item["repeated"]:
            item["note"] = ("the last dry run of this name advised this too, and the template "
                            "changed since without fixing it")
    _last_advice[template.name] = (key, given)
    _last_advice.move_to_end(template.name)
    while len(_last_advice) > MAX_ADVICE_KEPT:
        _last_advice.popitem(last=False)


def _answer_upload(db: Database, template: RobotTemplate, upload: Upload, report: dict,
                   taken: bool, dry: bool) -> dict:
    """The upload's answer, with the name check in its report; the robot stored unless `dry`,
    and only if every check passed."""
    _mark_repeated(template, report)
    report["checks"].insert(0, _name_check(template.name, taken))
    report["ok"] = report["ok"] and not taken
    adjusted = (report.get("derived") or {}).get("adjusted")
    if adjusted:  # the dry run took its own advice: the template as it passed is stored
        template = with_change(template, adjusted["fields"])
    # Stored with the envelope and products it proved written in: jobs are held to them.
    stored = template.proved().model_copy(update={"urdf": upload.stored_as})
    answer = {"name": template.name, "stored": False, "validation": report,
              "template": stored.model_dump(), "fields": FIELD_HELP}
    if dry:
        return answer
    if not report["ok"]:
        raise BadInput(validate.failure_summary(report))  # each failed check and its advice
    stored_robots.save_robot(db, template.name, stored.model_dump(mode="json"), upload.urdf,
                             upload.files)
    remember_workspace(template.name, report)
    return {**answer, "stored": True}


def _library_names(template: RobotTemplate) -> dict[str, str]:
    """The robot library's folders, left out of what an answer shows."""
    return {str(root.resolve()) + os.sep: "" for root in template.library_roots()}


async def _upload_report(template: RobotTemplate, upload: Upload,
                         placements: list[dict] | None, timeout_s: float) -> dict:
    """The dry run of an upload, its URDF and files staged in a scratch directory that lives
    until the child process is done with it."""
    with tempfile.TemporaryDirectory() as scratch:
        checked, names = template, _library_names(template)
        if upload.urdf is not None:
            staged = await run_in_threadpool(stage, upload, Path(scratch), template.name)
            checked = template.model_copy(update={"urdf": str(staged)})
            names = {str(staged): upload.stored_as, scratch: "upload", **names}
        return await _public_dry_run(checked, names, placements, timeout_s)


async def _existing_report(template: RobotTemplate, placements: list[dict] | None,
                           timeout_s: float) -> dict:
    """The dry run of a robot that exists: its URDF by the path this process found it at (the
    child knows no robot directory or store), named in the answer as the template names it."""
    names = _library_names(template)
    try:
        path = template.urdf_path()
    except ActFlexError:  # missing: the dry run's first check says so
        return await _public_dry_run(template, names, placements, timeout_s)
    names = {path: template.urdf, str(Path(path).parent) + os.sep: "", **names}
    checked = template.model_copy(update={"urdf": path})
    return await _public_dry_run(checked, names, placements, timeout_s)


def _quick_placements(template: RobotTemplate) -> list[dict[str, float]]:
    """One placement per product: the first corner of the grid the full dry run would use (a
    robot with a small cell of its own has a small grid)."""
    return template.proved_envelope().corners()[:1]


async def _public_dry_run(template: RobotTemplate, names: dict[str, str],
                          placements: list[dict] | None, timeout_s: float) -> dict:
    """The dry run's report, with server paths shown as the names the uploader gave."""
    try:
        return _public(await dry_run_elsewhere(template, placements, timeout_s), names)
    except ActFlexError as exc:  # whatever failed, the template is what is wrong
        raise BadInput(_without(str(exc), names), reason=exc.reason) from None


# --- the dry run's child process ------------------------------------------------------------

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
    reach, card = t.reach, t.card
    if reach is None or card is None:  # left to the URDF: as the template resolves
        try:
            resolved = resolve(t)
            reach, card = resolved.reach, resolved.card
        except ActFlexError:
            pass
    return {"name": t.name, "urdf": t.urdf, "primitives": t.primitives, "reach": reach,
            "card": card, "envelope": t.envelope.model_dump() if t.envelope else None,
            "products": t.products, "tool": what_it_holds(t.tools)}
