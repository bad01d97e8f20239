"""A model provider added by another package's entry point, with no change to app/."""

from __future__ import annotations

import logging
import textwrap
from pathlib import Path

import pytest

from app.bench.inprocess import run_one
from app.config import Settings
from app.llm.registry import BUILT_IN, PROVIDER_GROUP, build_registry, provider_factories
from app.store import queries as q
from app.store.db import open_database

PLUGIN = '''
from app.llm.base import BaseProvider
from app.llm.symbolic.provider import SymbolicProvider


class CountingProvider(BaseProvider):
    """Answers as the symbolic modules do, under its own name, counting its calls."""

    name = "counting"
    abilities = frozenset({"validate"})
    calls = 0

    def validate_model(self, model, options):
        from app.errors import BadInput
        if model == "refused":
            raise BadInput("counting serves no model called refused")

    def execute(self, request, model):
        type(self).calls += 1
        return SymbolicProvider().execute(request, model)


def create(context):
    return CountingProvider()


def broken(context):
    raise RuntimeError("this plugin cannot start")
'''


def install_plugin(root: Path, entries: str) -> None:
    """A distribution on sys.path as pip would leave it: a module and its dist-info."""
    (root / "counting_plugin.py").write_text(PLUGIN)
    info = root / "counting_plugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: counting-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[{PROVIDER_GROUP}]\n{textwrap.dedent(entries)}")


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    root = tmp_path / "site"
    root.mkdir()
    install_plugin(root, "counting = counting_plugin:create\nbroken = counting_plugin:broken\n")
    monkeypatch.syspath_prepend(str(root))
    yield
    import sys
    sys.modules.pop("counting_plugin", None)


def test_the_built_in_providers_are_entry_points_of_the_installed_package():
    installed = {name: ep.value for name, ep in provider_factories().items() if name in BUILT_IN}
    assert installed == BUILT_IN


def test_a_plugin_provider_runs_a_whole_job(plugin, tmp_path, caplog):
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'plugin.db'}", workers=0,
                        viser_port=0)
    db = open_database(settings.database_url)
    with caplog.at_level(logging.WARNING, logger="app.llm.registry"):
        registry = build_registry(settings, recorded=lambda job: [])
    assert {"counting", "symbolic", "ollama", "openai", "replay"} <= set(registry.names())
    assert "broken" not in registry.names()  # a plugin that fails is left out, and said so
    assert any("'broken'" in r.getMessage() and "cannot start" in r.getMessage()
               for r in caplog.records)
    with pytest.raises(Exception, match="no model called refused"):
        registry.resolve("counting:refused")  # its declared ability is asked

    import counting_plugin
    before = counting_plugin.CountingProvider.calls
    result = run_one(db, settings, registry, "SB", {}, models={"entity": "counting:any",
                                                             "action": "counting:any"},
                     pipeline={"entities": "per_step"})  # the entity module asked each step
    assert result["status"] == "succeeded", result
    assert counting_plugin.CountingProvider.calls - before == 4  # entity and action, two steps
    job = q.list_jobs(db, limit=1)[0]
    served = {(row.module, row.provider, row.model) for row in q.job_trace(db, job.id)}
    assert {("entity", "counting", "any"), ("action", "counting", "any"),
            ("goal", "symbolic", "symbolic")} <= served
    db.dispose()


def test_without_the_replay_store_there_is_no_replay_provider():
    registry = build_registry(Settings(workers=0))
    assert "replay" not in registry.names() and "symbolic" in registry.names()
