"""Robot description packages: an uploaded archive of one or more ROS-style package folders,
turned into one URDF that refers to its files by plain relative paths, plus exactly those files.

What an upload may hold (docs/robots.md; POST /api/robots):

- The archive: zip, tar, tar.gz/tgz, tar.bz2 or tar.xz, recognised by content. Only regular
  files and folders; absolute names, '..', links and devices are refused, and so are more than
  MAX_MEMBERS members or more than `max_bytes` unpacked.
- The description: the template's `urdf` names it by its path from the archive root. A name
  ending in `.xacro` is expanded by the xacro package (no ROS needed), without arguments.
  Its `${...}` expressions are evaluated by app/sim/xacro_eval.py, which runs no code (numbers,
  strings, properties, arithmetic, comparisons, math and a few listed functions); `$(find
  pkg)` is the package's folder in the archive, `$(env ...)` and `$(eval ...)` are refused and
  `$(optenv ...)` gives its default, and includes and `xacro.load_yaml` read only the
  archive's files. The expansion runs in a child process (app/sim/xacro_expand.py) with no
  environment, no network, limits, and as nobody when the service runs as root.
- The references: `filename` of every <mesh> and <texture> (outside <gazebo> blocks, whose
  plugins name libraries): `package://<pkg>/<path>` (see `package_folders`), a path relative
  to the description's folder, or, after xacro, a path under `$(find pkg)`. Anything else
  (file://, absolute paths, URLs, escapes out of the archive) is refused, and so is a file
  the archive lacks. Meshes are .obj, .stl or .dae (pybullet 3.2.7 reads .dae collision
  shapes too; the 3D view draws a stand-in for .dae, which trimesh reads only with pycollada);
  an .obj's material library and the textures it names come along when the archive has them.

Each referenced file is stored as `meshes/<its path from the archive root>`, and the URDF is
rewritten to say so; the store writes both into one folder (app/store/robots.py).
"""

from __future__ import annotations

import gzip
import io
import lzma
import os
import posixpath
import stat
import tarfile
import tempfile
import xml.etree.ElementTree as ET
import zipfile
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import IO, Literal

from app.errors import BadInput, TooLarge
from app.sim.sandbox import inside, public
from app.sim.xacro_expand import expand_xacro

MAX_MEMBERS = 10_000  # files and folders in one archive
MESH_FORMATS = (".obj", ".stl", ".dae")  # what pybullet loads
STORED_PREFIX = "meshes"
ARCHIVE_SUFFIXES = (".zip", ".tar.gz", ".tgz", ".tar.xz", ".txz", ".tar.bz2", ".tar")
# What a damaged or unsupported archive raises while it is read.
DAMAGED = (zipfile.BadZipFile, tarfile.TarError, EOFError, zlib.error, lzma.LZMAError,
           gzip.BadGzipFile, NotImplementedError)


@dataclass
class Description:
    """A package's robot, ready to store: the rewritten URDF and the files it refers to."""

    urdf: bytes
    files: dict[str, bytes]  # path relative to the URDF -> content
    references: dict[str, str]  # each reference as the URDF wrote it -> its stored path
    srdf: bytes | None = None  # the SRDF the template names, as it is in the archive


def read_package(archive: bytes, description: str, *, max_bytes: int,
                 archive_name: str = "", srdf: str | None = None) -> Description:
    """The robot `description` (a path from the archive root) of the package `archive`, and the
    `srdf` file when named; BadInput or TooLarge say what is wrong, naming files as the
    archive does."""
    with tempfile.TemporaryDirectory(prefix="actflex-package-") as scratch:
        root = Path(scratch).resolve() / "package"  # resolved: messages drop this prefix
        root.mkdir()
        unpack(archive, root, max_bytes)
        source = _description_file(root, description)
        packages = package_folders(root, archive_stem(archive_name))
        expanded = source.name.endswith(".xacro")
        urdf = expand_xacro(root, source, packages) if expanded else source.read_bytes()
        base = source.parent.relative_to(root).as_posix()
        urdf, stored, references = rewrite_references(urdf, root, base, packages,
                                                      expanded=expanded)
        files = {name: (root / path).read_bytes() for name, path in stored.items()}
        semantic = _description_file(root, srdf, "srdf").read_bytes() if srdf else None
    return Description(urdf, files, references, semantic)


def archive_stem(filename: str) -> str:
    """The upload's file name without folders and archive suffix: my_arm.tar.gz -> my_arm."""
    name = PurePosixPath(filename.replace("\\", "/")).name
    for suffix in ARCHIVE_SUFFIXES:
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return name


# ---- unpacking ---------------------------------------------------------------------------

@dataclass
class _Member:
    """One archive member, whichever the format."""

    name: str
    kind: Literal["file", "dir", "link", "other"]
    open: Callable[[], IO[bytes]]


def unpack(data: bytes, into: Path, max_bytes: int) -> None:
    """Unpack a zip or tar archive (plain, gzip, bzip2 or xz) into `into`, refusing what could
    write outside it or exhaust the disk."""
    try:
        if zipfile.is_zipfile(io.BytesIO(data)):
            with zipfile.ZipFile(io.BytesIO(data)) as zf:
                _extract(_zip_members(zf), into, max_bytes)
            return
        try:
            tf = tarfile.open(fileobj=io.BytesIO(data), mode="r:*")
        except tarfile.ReadError:
            raise BadInput("the package is not a zip, tar, tar.gz, tar.bz2 or tar.xz "
                           "archive") from None
        with tf:
            _extract(_tar_members(tf), into, max_bytes)
    except DAMAGED as exc:
        raise BadInput(f"the package archive cannot be read: {exc}") from None


def _zip_members(zf: zipfile.ZipFile) -> Iterator[_Member]:
    for info in zf.infolist():
        yield _Member(info.filename, _zip_kind(info), lambda info=info: zf.open(info))


def _zip_kind(info: zipfile.ZipInfo) -> Literal["file", "dir", "link", "other"]:
    """What a zip member is: its name says folder, its Unix mode (if a Unix tool wrote it) the
    rest; no mode at all is a plain file."""
    file_type = stat.S_IFMT(info.external_attr >> 16)
    if info.is_dir():
        return "dir"
    if file_type == stat.S_IFLNK:
        return "link"
    return "file" if file_type in (0, stat.S_IFREG) else "other"


def _tar_members(tf: tarfile.TarFile) -> Iterator[_Member]:
    for info in tf:
        kind = ("dir" if info.isdir() else "file" if info.isreg()
                else "link" if info.issym() or info.islnk() else "other")
        yield _Member(info.name, kind, lambda info=info: tf.extractfile(info))


def _extract(members: Iterator[_Member], into: Path, max_bytes: int) -> None:
    """Write regular files and folders below `into`, counting members and bytes as they come
    (a zip's declared sizes may lie)."""
    total = 0
    for count, member in enumerate(members, start=1):
        if count > MAX_MEMBERS:
            raise TooLarge(f"the package has more than {MAX_MEMBERS} files and folders")
        rel = member_path(member.name)
        if member.kind == "link":
            raise BadInput(f"the package holds a link, {member.name!r}: put the file itself "
                           "in the archive (links are refused)")
        if member.kind == "other":
            raise BadInput(f"the package holds {member.name!r}, which is neither a file nor a "
                           "folder (devices and pipes are refused)")
        target = into.joinpath(*rel.parts)
        try:
            if member.kind == "dir":
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            with member.open() as src, open(target, "xb") as dst:  # x: never overwrite
                total = _copy(src, dst, total, max_bytes)
        except FileExistsError:
            raise BadInput(f"the package holds {member.name!r} twice") from None
        except (NotADirectoryError, IsADirectoryError):
            raise BadInput(f"the package holds {member.name!r} both as a file and as a "
                           "folder") from None


def member_path(name: str) -> PurePosixPath:
    """An archive member's name as a path below the archive root; BadInput for an absolute
    name or one that climbs out with '..' (zip slip)."""
    rel = PurePosixPath(name)
    if "\\" in name or "\0" in name or rel.is_absolute() or ".." in rel.parts:
        raise BadInput(f"the package holds {name[:120]!r}: member names must be relative "
                       "paths inside the archive, without '..'")
    return rel


def _copy(src: IO[bytes], dst: IO[bytes], total: int, max_bytes: int) -> int:
    """Copy `src` to `dst`; the bytes unpacked so far, refusing more than `max_bytes`."""
    while chunk := src.read(1 << 16):
        total += len(chunk)
        if total > max_bytes:
            raise TooLarge(f"the package unpacks to more than {max_bytes} bytes (setting "
                           "max_robot_package_bytes)")
        dst.write(chunk)
    return total


# ---- the description and its packages ----------------------------------------------------

def _description_file(root: Path, description: str, field: str = "urdf") -> Path:
    """The file the template's `urdf` (or `srdf`) names in the archive; BadInput lists the
    candidates."""
    rel = PurePosixPath(description.strip())
    if rel.parts and not rel.is_absolute() and ".." not in rel.parts:
        path = root.joinpath(*rel.parts)
        if path.is_file():
            return path
    ends = (".urdf", ".xacro") if field == "urdf" else (".srdf",)
    found = sorted(p.relative_to(root).as_posix() for p in root.rglob("*")
                   if p.is_file() and p.name.endswith(ends))
    listed = ", ".join(found[:12]) + (", ..." if len(found) > 12 else "") or "none"
    what = "URDF and xacro" if field == "urdf" else "SRDF"
    raise BadInput(f"{field} {description!r} is not a file of the package; name it by its "
                   f"path from the archive root. Its {what} files: {listed}")


def package_folders(root: Path, archive_stem: str = "") -> dict[str, str]:
    """Each package name the archive answers to -> its folder from the archive root ('' is the
    root). Best first: a folder whose package.xml declares the name, a folder of that name
    holding a package.xml, any folder of that name, the root when the archive file has that
    name; among equals the shallowest, then the first by name."""
    best: dict[str, tuple[int, int, str]] = {}

    def offer(name: str, rank: int, rel: str) -> None:
        key = (rank, len(PurePosixPath(rel).parts), rel)
        if name and (name not in best or key < best[name]):
            best[name] = key

    for folder in [root, *sorted(p for p in root.rglob("*") if p.is_dir())]:
        rel = folder.relative_to(root).as_posix() if folder != root else ""
        manifest = folder / "package.xml"
        if manifest.is_file():
            offer(_declared_name(manifest), 0, rel)
        if rel:
            offer(folder.name, 1 if manifest.is_file() else 2, rel)
    offer(archive_stem, 3, "")
    return {name: key[2] for name, key in best.items()}


def _declared_name(manifest: Path) -> str:
    """The <name> a package.xml declares ('' when it cannot be read)."""
    try:
        return (ET.parse(manifest).getroot().findtext("name") or "").strip()
    except ET.ParseError:
        return ""


# ---- references ----------------------------------------------------------------------------

def rewrite_references(urdf: bytes, root: Path, base: str, packages: dict[str, str], *,
                       expanded: bool = False) -> tuple[bytes, dict[str, str], dict[str, str]]:
    """The URDF with every file reference a path under meshes/; the stored paths -> their files
    in the archive; each reference as written -> its stored path. `base` is the description's
    folder from the archive root; `expanded` allows the absolute paths xacro's $(find) makes."""
    try:
        robot = ET.fromstring(urdf)
    except ET.ParseError as exc:
        raise BadInput(f"the robot description is not well-formed XML: {exc}") from None
    stored: dict[str, str] = {}
    references: dict[str, str] = {}
    for element in _referencing(robot):
        ref = element.get("filename", "").strip()
        found = resolve_reference(ref, root, base, packages, expanded=expanded)
        if element.tag == "mesh":
            _check_mesh_format(ref, found, root)
        name = f"{STORED_PREFIX}/{found}"
        element.set("filename", name)
        stored[name] = found
        references[public(ref, root)] = name
        for extra in _companions(root, found):  # an .obj's materials and their textures
            stored[f"{STORED_PREFIX}/{extra}"] = extra
    return ET.tostring(robot, encoding="utf-8", xml_declaration=True), stored, references


def _referencing(element: ET.Element) -> Iterator[ET.Element]:
    """The <mesh> and <texture> elements naming a file, outside <gazebo> blocks."""
    for child in element:
        if child.tag == "gazebo":
            continue
        if child.tag in ("mesh", "texture") and child.get("filename") is not None:
            yield child
        yield from _referencing(child)


def resolve_reference(ref: str, root: Path, base: str, packages: dict[str, str], *,
                      expanded: bool = False) -> str:
    """The archive file `ref` names, as a path from the archive root; BadInput names `ref` when
    it is not a package:// or relative reference, leaves the archive or names nothing."""
    shown = public(ref, root)
    local = ref.removeprefix("file://") if expanded else ref
    if ref.startswith("package://"):
        pkg, _, rest = ref.removeprefix("package://").partition("/")
        if pkg not in packages:
            raise BadInput(f"the URDF refers to {shown!r}, but the archive has no package "
                           f"{pkg!r}: add a folder {pkg}/ (with its package.xml) holding "
                           f"{rest or 'the file'}")
        path = posixpath.join(packages[pkg], rest)
    elif expanded and os.path.isabs(local) and inside(Path(local), root):
        path = Path(local).relative_to(root).as_posix()  # $(find pkg)/... after xacro
    elif not ref or "://" in ref or ref.startswith("/") or "\\" in ref:
        raise BadInput(f"the URDF refers to {shown!r}: a package's URDF may refer to files "
                       "only as package://<package>/<path> or by a path relative to itself")
    else:
        path = posixpath.join(base, ref)
    normal = posixpath.normpath(path)
    if normal == ".." or normal.startswith(("../", "/")):
        raise BadInput(f"the URDF refers to {shown!r}, which is outside the archive")
    if not (root / normal).is_file():
        raise BadInput(f"the URDF refers to {shown!r}, but the archive has no file {normal}")
    return normal


def _check_mesh_format(ref: str, found: str, root: Path) -> None:
    """Refuse a mesh pybullet cannot read (it would leave the link without a shape)."""
    suffix = PurePosixPath(found).suffix.lower()
    if suffix not in MESH_FORMATS:
        raise BadInput(f"the URDF's mesh {public(ref, root)!r} is a {suffix or 'suffix-less'} "
                       f"file; pybullet reads {', '.join(MESH_FORMATS)} meshes: convert it")
    if suffix == ".stl":
        problem = stl_problem(root / found)
        if problem:
            raise BadInput(f"the URDF's mesh {public(ref, root)!r} is not a sound STL file: "
                           f"{problem}")


def stl_problem(path: Path) -> str | None:
    """Why pybullet should not be given this STL file (a binary one whose triangle count does
    not match its size makes pybullet read past its end), or None."""
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(84)
    if head.startswith(b"solid") and b"\0" not in head:
        return None  # ASCII: pybullet parses it line by line
    if len(head) < 84:
        return f"{size} bytes, shorter than a binary STL's 84-byte header"
    count = int.from_bytes(head[80:84], "little")
    if size != 84 + 50 * count:
        return (f"its header claims {count} triangles ({84 + 50 * count} bytes), the file has "
                f"{size} bytes")
    return None


def _companions(root: Path, found: str) -> list[str]:
    """Files pybullet reads beside an .obj: its material libraries and their diffuse textures
    (those the archive has; pybullet goes on without a missing one)."""
    if not found.lower().endswith(".obj"):
        return []
    libraries = _named_in(root, found, b"mtllib")
    return [*libraries, *(image for lib in libraries for image in _named_in(root, lib, b"map_Kd"))]


def _named_in(root: Path, found: str, keyword: bytes) -> list[str]:
    """The archive files that the `keyword` lines of the text file `found` name, relative to
    its folder (the file name ends the line, after any options)."""
    folder, out = posixpath.dirname(found), []
    for line in (root / found).read_bytes().splitlines():
        words = line.strip().split()
        if len(words) >= 2 and words[0] == keyword:
            path = posixpath.normpath(posixpath.join(folder, words[-1].decode("utf-8", "replace")))
            if path != ".." and not path.startswith(("../", "/")) and (root / path).is_file():
                out.append(path)
    return out


