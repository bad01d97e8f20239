"""What keeps an upload's children (the xacro expansion, the dry run) apart from the service:
the environment they get, their network, the folders they may read, and how paths inside an
upload's scratch folder are checked and shown."""

from __future__ import annotations

import functools
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

log = logging.getLogger(__name__)
APP_PARENT = Path(__file__).resolve().parents[2]  # what a child imports `app` from
NOBODY = 65534  # the user the xacro child becomes when the service runs as root
CHILD_ENV = {"PYTHONUTF8": "1", "LANG": "C.UTF-8"}  # all the environment a child gets


@functools.cache
def no_network_prefix() -> tuple[str, ...]:
    """`unshare --net --` (root) or `unshare --user --net --` (anyone else) if it works here,
    else nothing (a container without the right to make namespaces; logged once)."""
    unshare = shutil.which("unshare")
    if unshare is not None:
        prefix = (unshare, *(("--net",) if os.getuid() == 0 else ("--user", "--net")), "--")
        tried = subprocess.run([*prefix, "true"], capture_output=True, timeout=10, check=False)
        if tried.returncode == 0:
            return prefix
    log.warning("xacro expansions and dry runs run with the network: this machine cannot make "
                "a network namespace (unshare)")
    return ()


def open_folder() -> str:
    """A folder every user may pass through (the service's own temporary folder may not be)."""
    for folder in (tempfile.gettempdir(), "/tmp", "/dev/shm"):
        path = Path(folder).resolve()
        if path.is_dir() and all(os.stat(p).st_mode & 0o001 for p in (path, *path.parents)):
            return str(path)
    return tempfile.gettempdir()


def readable_by_others(root: Path) -> None:
    """Let the unprivileged child read (never write) the copied package."""
    for folder, _dirs, files in os.walk(root):
        os.chmod(folder, 0o755)
        for name in files:
            path = Path(folder) / name
            if not path.is_symlink():
                os.chmod(path, 0o644)


def inside(path: Path, root: Path) -> bool:
    """Whether `path`, taken literally ('..' folded), lies in `root`."""
    return Path(os.path.normpath(path)).is_relative_to(root)


def public(text: str, root: Path) -> str:
    """`text` with the scratch folder's path left out: files as named from the archive root."""
    return text.replace(str(root) + os.sep, "").replace(str(root), ".")
