"""Event types are defined once (app/store/events.py): the store refuses others, the API lists
them, and the monitor subscribes to what the API lists."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from app.store import queries as q
from app.store.db import open_database
from app.store.events import EVENT_TYPES

ROOT = Path(__file__).resolve().parents[2]
TYPE = re.compile(r"^(job|step|plan|prompt|scene|arm)\.[a-z_]+$|^model_call$")


def _literals() -> set[str]:
    """Every string in app/ shaped like an event type, and the loop's progress and finish
    names (which become step.<name>)."""
    found: set[str] = set()
    for path in (ROOT / "app").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                    and TYPE.match(node.value) and node.value != "job.id":
                found.add(node.value)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                name, args = node.func.attr, node.args
                position = {"step_progress": 1, "step_finished": 1, "progress": 0}.get(name)
                if position is not None and len(args) > position \
                        and isinstance(args[position], ast.Constant):
                    found.add(f"step.{args[position].value}")
    return found


def test_every_event_the_code_writes_is_listed():
    written = _literals()
    assert {"step.entity", "step.succeeded", "job.halted", "model_call"} <= written  # it reads
    assert written - set(EVENT_TYPES) == set()


def test_the_store_refuses_an_unlisted_event_type(tmp_path):
    db = open_database(f"sqlite:///{tmp_path / 'events.db'}")
    job = q.create_job(db, cad_bytes=b"x", media_type="image/png", task="t", robot="panda",
                       scene="SB", placement={}, models={})
    with pytest.raises(ValueError, match="unknown event type 'step.bogus'"):
        q.add_job_event(db, job.id, "step.bogus", {})
    assert q.add_job_event(db, job.id, "plan.warning", {"warning": "w"}) > 0
    db.dispose()


def test_the_api_lists_them_and_the_monitor_listens_to_that_list(server_factory):
    server = server_factory()
    with server.client() as c:
        listed = c.get("/api/events/types").json()
    assert [e["type"] for e in listed] == list(EVENT_TYPES)
    assert all(e["meaning"] for e in listed)
    script = (ROOT / "static" / "app.js").read_text()
    assert '"/events/types"' in script
    assert '"step.entity"' not in script  # no copy of the list to fall out of step
