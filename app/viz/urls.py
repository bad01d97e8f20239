"""How a browser asks the 3D view for a job or a robot (kept free of viser imports for the API)."""

from __future__ import annotations

JOB_PATH = "/job/"  # websocket path prefix: ws://HOST:PORT/job/<job id>
ROBOT_PATH = "/robot/"  # ws://HOST:PORT/robot/<robot name>: the robot at home in its cell


def viewer_url(host: str, port: int, job_id: str | None = None) -> str:
    """The page that shows `job_id` (or the newest job) in the 3D view."""
    base = f"http://{host}:{port}/"
    return f"{base}?websocket=ws://{host}:{port}{JOB_PATH}{job_id}" if job_id else base


def robot_viewer_url(host: str, port: int, robot: str) -> str:
    """The page that shows the robot called `robot` at home in its cell, without a job."""
    return f"http://{host}:{port}/?websocket=ws://{host}:{port}{ROBOT_PATH}{robot}"
