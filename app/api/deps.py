"""Dependencies shared by the routes: the store, settings, the provider registry and the
robot library."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Path, Query, Request

from app.config import Settings
from app.jobs.intake import robot_library
from app.llm.registry import Registry
from app.sim.robot import RobotLibrary
from app.store.db import Database


def get_db(request: Request) -> Database:
    return request.app.state.db


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_registry(request: Request) -> Registry:
    return request.app.state.registry


def get_robots(request: Request) -> RobotLibrary:
    """The robots this service runs: uploads in its store, its robot directory, the built-in."""
    return robot_library(request.app.state.settings, request.app.state.db)


DbDep = Annotated[Database, Depends(get_db)]
RobotsDep = Annotated[RobotLibrary, Depends(get_robots)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
RegistryDep = Annotated[Registry, Depends(get_registry)]

# SQLite (and PostgreSQL's bigint) hold signed 64-bit integers: a larger id or sequence number
# is refused with a 422 here instead of overflowing in the driver (a 500).
MAX_ROW_ID = 2**63 - 1
RowId = Annotated[int, Path(ge=0, le=MAX_ROW_ID)]
AfterSeq = Annotated[int, Query(ge=0, le=MAX_ROW_ID, description="resume after this sequence "
                                "number")]
