"""Where the files that ship beside the code are: static/ (the monitor) and robot_templates/.

A checkout keeps them at the repository's top, next to app/; a wheel carries them inside the
package, under app/_data/ (setup.py copies them there when it builds). Both are found."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


def shipped(name: str) -> Path:
    """The shipped folder `name`: inside an installed wheel, else in the source tree."""
    installed = PACKAGE / "_data" / name
    return installed if installed.is_dir() else PACKAGE.parent / name


STATIC_DIR = shipped("static")
TEMPLATES_DIR = shipped("robot_templates")


def release() -> str:
    """The installed distribution's version (pyproject.toml is the one place it is written)."""
    try:
        return version("actflex")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "0+unknown"
