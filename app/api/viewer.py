"""Where the 3D view (viser) listens, so the monitor can embed it."""

from __future__ import annotations

from fastapi import APIRouter, Query, Request

from app.viz.urls import JOB_PATH, ROBOT_PATH

router = APIRouter(tags=["viewer"])


@router.get("/viewer")
def viewer_info(request: Request) -> dict:
    """`{"enabled", "port", "job_path", "robot_path"}`: the page for job X is
    `http://HOST:PORT/?websocket=ws://HOST:PORT{job_path}X` (HOST: the one you reached us on),
    and the one that shows robot R at home `...{robot_path}R`."""
    viewer = getattr(request.app.state, "viewer", None)
    return {"enabled": viewer is not None, "port": viewer.port if viewer else None,
            "job_path": JOB_PATH, "robot_path": ROBOT_PATH}


@router.get("/viewer/tabs")
def viewer_tabs(request: Request, job: str | None = Query(None, max_length=64),
                robot: str | None = Query(None, max_length=128)) -> dict:
    """`{"tabs": n}`: how many open tabs of the 3D view have drawn this job (or this robot at
    home). A page embedding the view shows "loading" until the count grows."""
    viewer = getattr(request.app.state, "viewer", None)
    return {"tabs": viewer.tabs_showing(job, robot) if viewer is not None else 0}
