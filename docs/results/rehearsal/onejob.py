"""Six right-order jobs (SB, DB, FB at two paper placements) in a fresh store, with rehearsal
and memory both on (`on`) or both off (`off`): the command the side-by-side timing of
docs/RESULTS.md ("Rehearsal") alternates. Run from the repository: python onejob.py on."""

import sys
import tempfile

from app.bench.inprocess import run_one
from app.config import Settings
from app.llm.registry import build_registry
from app.store.db import open_database

on = sys.argv[1] == "on"
url = f"sqlite:///{tempfile.mkdtemp()}/store.db"
settings = Settings(database_url=url, workers=0, viser_port=0)
db, registry = open_database(url), build_registry(settings)
for product in ("SB", "DB", "FB"):
    for placement in ({"x": -0.1, "y": -0.1, "z": 0.0}, {"x": 0.1, "y": 0.0, "z": 0.2}):
        run = run_one(db, settings, registry, product, placement,
                      pipeline={"rehearse": on, "memory": on})
        assert run["status"] == "succeeded", run
