"""Reading a robot upload: the template's text, a description package, a URDF and the mesh
files it names, each bounded in size and checked for paths that climb out; and staging them
in a scratch directory for the dry run."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from fastapi import UploadFile

from app.errors import BadInput, TooLarge
from app.sim.robot import FILENAME_ATTR, RobotTemplate, parse_template
from app.sim.robot_package import read_package
from app.sim.srdf import disabled_pairs


@dataclass
class Upload:
    """Where a template's URDF comes from: uploaded bytes and the files they refer to, or
    (urdf None) the robot library; `stored_as` is the template's urdf as stored."""

    urdf: bytes | None
    files: dict[str, bytes]
    stored_as: str
    contacts: list[tuple[str, str]] | None = None  # the SRDF's disabled pairs, when it has one


def parse_upload(text: bytes) -> RobotTemplate:
    """The uploaded template, which must be UTF-8 YAML."""
    try:
        return parse_template(text.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise BadInput("the template is not UTF-8 text") from exc


def from_package(template: RobotTemplate, archive: bytes, filename: str,
                  max_bytes: int) -> Upload:
    """The URDF the template names in the archive, rewritten, exactly the files it uses, and
    the disabled pairs of the SRDF it names."""
    found = read_package(archive, template.urdf, max_bytes=max_bytes, archive_name=filename,
                         srdf=template.srdf)
    contacts = disabled_pairs(found.srdf) if found.srdf is not None else None
    return Upload(found.urdf, found.files, template.urdf, contacts)


def with_contacts(template: RobotTemplate, upload: Upload) -> RobotTemplate:
    """The template as stored: the SRDF's pairs added to its allowed_contacts, `srdf` read."""
    if template.srdf is None:
        return template
    if upload.contacts is None:
        raise BadInput("srdf names a file of an uploaded package: upload the package with it")
    pairs = list(dict.fromkeys([*template.allowed_contacts, *upload.contacts]))
    return template.model_copy(update={"srdf": None, "allowed_contacts": pairs})


MESH_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*(/[A-Za-z0-9_][A-Za-z0-9_.-]*){0,3}$")


async def read_meshes(uploads: list[UploadFile], limit: int,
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
        data = await read_limited(upload, limit - total)
        total += len(data)
        files[name] = data
    return files


async def read_limited(upload: UploadFile, limit: int) -> bytes:
    """An uploaded file of at most `limit` bytes; TooLarge beyond."""
    data = await upload.read(limit + 1)
    if len(data) > limit:
        raise TooLarge(f"{upload.filename or 'upload'} is larger than {limit} bytes")
    return data


def stage(upload: Upload, scratch: Path, name: str) -> Path:
    """Write the uploaded URDF as <name>.urdf and its files next to it, as it names them."""
    staged = scratch / f"{name}.urdf"
    staged.write_bytes(upload.urdf or b"")
    for file, data in upload.files.items():
        (scratch / file).parent.mkdir(parents=True, exist_ok=True)
        (scratch / file).write_bytes(data)
    return staged
