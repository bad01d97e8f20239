"""A package's .xacro description expanded to URDF in a child process that runs no code of the
package's: its `${...}` through app/sim/xacro_eval.py, its substitutions held to the archive,
the child without environment or network, limited, and as nobody when the service is root
(docs/ROBOT_PACKAGES.md, what a package may use)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from app.errors import BadInput
from app.sim.sandbox import (
    APP_PARENT,
    CHILD_ENV,
    NOBODY,
    inside,
    no_network_prefix,
    open_folder,
    public,
    readable_by_others,
)

XACRO_SECONDS = 30.0
XACRO_MEMORY = 1024 * 1024 * 1024  # the xacro child's address space, bytes
MAX_EXPANDED = 16 * 1024 * 1024  # bytes of URDF an expansion may give


def expand_xacro(root: Path, source: Path, packages: dict[str, str]) -> bytes:
    """`source` expanded by xacro in a child process. Expressions cannot run code (app/sim/
    xacro_eval.py); the child is the second line of defence: no environment, an empty working
    directory, no network (its own network namespace, by `unshare`), limits on memory, CPU
    time, open files and file writes, and, when the service runs as root, the user nobody."""
    shown = source.relative_to(root).as_posix()
    code = (f"import sys; sys.path.insert(0, {str(APP_PARENT)!r}); "
            "from app.sim.xacro_expand import _xacro_child; _xacro_child()")
    with tempfile.TemporaryDirectory(prefix="actflex-xacro-", dir=open_folder()) as scratch:
        os.chmod(scratch, 0o755)
        empty, staged = Path(scratch) / "cwd", Path(scratch) / "package"
        empty.mkdir(mode=0o755)
        if os.getuid() == 0:  # the child reads a copy as nobody, where nobody may look
            shutil.copytree(root, staged, symlinks=True)
            readable_by_others(staged)
        else:
            staged = root
        command = [sys.executable, "-I", "-B", "-c", code, str(staged),
                   str(staged / source.relative_to(root)), json.dumps(packages)]
        try:
            done = _run_without_network(command, str(empty))
        except subprocess.TimeoutExpired:
            raise BadInput(f"xacro did not expand {shown} within {XACRO_SECONDS:.0f} s") from None
    if done.returncode != 0:
        lines = done.stderr.decode("utf-8", "replace").strip().splitlines() or ["it failed"]
        reason = "out of memory" if "MemoryError" in lines[-1] else lines[-1]
        if done.returncode < 0:  # killed by a limit (CPU time, memory)
            reason = f"the expansion was stopped by a limit (signal {-done.returncode})"
        raise BadInput(f"xacro cannot expand {shown}: "
                       f"{public(public(reason[:400], staged), root)}")
    # $(find pkg) gave the copy's folders: the references are checked against the original
    return done.stdout.replace(str(staged).encode(), str(root).encode())


def _run_without_network(command: list[str], cwd: str) -> subprocess.CompletedProcess:
    """Run the xacro child, in a network namespace of its own when this machine allows one."""
    return subprocess.run([*no_network_prefix(), *command], capture_output=True, cwd=cwd,
                          timeout=XACRO_SECONDS, env=CHILD_ENV, check=False)


def _xacro_child() -> None:
    """The child's side: limits first, then xacro, then (as root) the user nobody; expand argv's
    description to stdout, or print the reason and exit 1."""
    import resource
    import signal

    root, source, packages = Path(sys.argv[1]), Path(sys.argv[2]), json.loads(sys.argv[3])
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails, not kills
    for limit, value in ((resource.RLIMIT_AS, XACRO_MEMORY),
                         (resource.RLIMIT_CPU, int(XACRO_SECONDS)),
                         (resource.RLIMIT_FSIZE, 0), (resource.RLIMIT_NOFILE, 64)):
        resource.setrlimit(limit, (value, value))
    # Everything an expansion imports, loaded before the user changes (nobody may not read
    # the interpreter's folders).
    import xml.dom.expatbuilder  # noqa: F401
    import xml.dom.minidom  # noqa: F401

    import xacro  # noqa: F401
    import yaml  # noqa: F401
    from xacro import substitution_args  # noqa: F401

    from app.sim import xacro_eval  # noqa: F401
    if os.getuid() == 0:
        os.setgroups([])
        os.setgid(NOBODY)
        os.setuid(NOBODY)
        resource.setrlimit(resource.RLIMIT_NPROC, (0, 0))
    try:
        urdf = _expand_here(root, source, packages)
    except Exception as exc:  # whatever xacro raises, its text is the reason
        print(_located(str(exc).replace("\n", " "), root), file=sys.stderr)
        sys.exit(1)
    if len(urdf) > MAX_EXPANDED:
        print(f"the expanded URDF is over {MAX_EXPANDED} bytes", file=sys.stderr)
        sys.exit(1)
    sys.stdout.buffer.write(urdf)


def _located(message: str, root: Path) -> str:
    """The message with the file and line of the expression it names, when one is named."""
    import re

    named = re.search(r"when evaluating expression '(.+)'", message)
    if named is None:
        return message
    needle = "${" + named.group(1) + "}"
    for path in sorted(root.rglob("*.xacro")):
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if needle in line:
                return f"{path.relative_to(root).as_posix()} line {number}: {message}"
    return message


def _expand_here(root: Path, source: Path, packages: dict[str, str]) -> bytes:
    """Expand `source` with xacro's substitutions held to the archive (see the module doc)."""
    import xacro
    from xacro import substitution_args as subst

    from app.sim import xacro_eval

    def find(pkg: str) -> str:
        if pkg not in packages:
            raise subst.SubstitutionException(f"$(find {pkg}): the archive has no package "
                                              f"{pkg!r}")
        return str(root / packages[pkg])

    def no_env(name: str) -> str:
        raise subst.SubstitutionException(f"$(env {name}) is not supported: packages are "
                                          "expanded without an environment")

    def no_eval(_expression: str, _context: dict) -> str:
        raise subst.SubstitutionException("$(eval ...) is not supported: write the "
                                          "expression as ${...}")

    def held_to_archive(spec: str) -> str:
        path = plain_abs_filename(spec)
        if not inside(Path(os.path.realpath(path)), root):
            raise xacro.XacroException(f"{spec!r} is outside the archive; xacro may read only "
                                       "the archive's files")
        return path

    plain_abs_filename = xacro.abs_filename_spec
    subst._eval_find = find  # xacro 2.2.0 looks these up at call time
    subst._eval_env = no_env
    subst._eval_optenv = lambda name, default="": default
    subst._eval = no_eval
    xacro.abs_filename_spec = held_to_archive  # includes and load_yaml go through it
    xacro.root_dir = str(root)  # what $(cwd) gives
    xacro_eval.install(xacro)  # ${...} without Python's eval
    # process_file without its banner, which would name the scratch folder
    xacro.init_stacks(str(source))
    doc = xacro.parse(None, str(source))
    xacro.process_doc(doc)
    return doc.toprettyxml(indent="  ", encoding="utf-8")

