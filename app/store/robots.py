"""Uploaded robot templates in the store: the template's YAML, its URDF and the files the URDF
refers to as blobs, so a worker on any host loads an uploaded robot from the database alone.

pybullet reads a URDF from a file, so each process writes the stored files into a cache
directory of its own (by content hash: a file is written once and never changes) and hands
the simulator the path.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from functools import lru_cache
from pathlib import Path, PurePosixPath
from typing import Any

import yaml
from sqlmodel import select

from app.config import Settings
from app.errors import Conflict
from app.store import queries as q
from app.store.engines import Database
from app.store.retry import make_restart_safe
from app.store.tables import Blob, RobotTemplate


def save_robot(db: Database, name: str, template: dict[str, Any], urdf: bytes | None,
               files: dict[str, bytes] | None = None) -> None:
    """Store an uploaded template (and its URDF and mesh files) in one transaction; Conflict
    if the name is taken."""
    with db.write() as s:
        if s.get(RobotTemplate, name) is not None:
            raise Conflict(f"a robot named {name!r} exists already")
        urdf_sha = q.put_blob(s, urdf, "application/xml") if urdf is not None else None
        stored = {path: q.put_blob(s, data, "application/octet-stream")
                  for path, data in (files or {}).items()}
        s.add(RobotTemplate(name=name, template=yaml.safe_dump(template, sort_keys=False),
                            urdf_sha256=urdf_sha, files=stored or None,
                            created_at=time.time()))


def robot_names(db: Database) -> list[str]:
    with db.read() as s:
        return list(s.exec(select(RobotTemplate.name)))


@lru_cache(maxsize=1)
def cache_dir() -> Path:
    """Where this process writes stored URDFs (the setting robot_cache, else one per user)."""
    base = Settings().robot_cache or Path(tempfile.gettempdir()) / f"actflex-robots-{os.getuid()}"
    return Path(base)


def stored_templates(db: Database, cache: Path | None = None, *,
                     name: str | None = None) -> dict[str, tuple[dict, str | None]]:
    """Every uploaded template (or only the one called `name`) by name: its fields, and the
    local path of its URDF (None when it names one of the robot library)."""
    cache = cache or cache_dir()
    query = select(RobotTemplate).order_by(RobotTemplate.name)
    if name is not None:
        query = query.where(RobotTemplate.name == name)
    with db.read() as s:
        rows = list(s.exec(query))
    out: dict[str, tuple[dict, str | None]] = {}
    for row in rows:
        data = yaml.safe_load(row.template)
        path = _materialise(db, row, cache) if row.urdf_sha256 else None
        out[row.name] = (data, path)
    return out


def _materialise(db: Database, row: RobotTemplate, cache: Path) -> str:
    """The URDF of `row` and its files in the cache (written once per content); its path."""
    assert row.urdf_sha256 is not None
    # One folder per URDF and set of files: two robots sharing a URDF may differ in meshes.
    key = json.dumps([row.urdf_sha256, sorted((row.files or {}).items())])
    folder = cache / hashlib.sha256(key.encode()).hexdigest()[:24]
    urdf = folder / f"{row.name}.urdf"
    wanted = {PurePosixPath(p): sha for p, sha in (row.files or {}).items()}
    missing = [(urdf, row.urdf_sha256)] if not urdf.is_file() else []
    missing += [(folder / p, sha) for p, sha in wanted.items() if not (folder / p).is_file()]
    if missing:
        with db.read() as s:
            for path, sha in missing:
                blob = s.get(Blob, sha)
                if blob is None:
                    continue
                _write_atomic(path, blob.data)
    return str(urdf)


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".part")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
