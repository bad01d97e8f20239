"""Robot description packages (issue 20): a zip or tar of ROS-style package folders, uploaded
with POST /api/robots, unpacked safely, its xacro expanded, its references rewritten, stored,
and loaded in pybullet from the store as a worker on another host would."""

from __future__ import annotations

import io
import json
import tarfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import yaml

from app.sim.robot_package import package_folders, read_package

ROOT = Path(__file__).resolve().parents[2]
PKG = "my_arm_description"

# A template for the toy arm below; its numbers are not meant to pass the cell's checks.
ARM = {
    "name": "toy_arm", "urdf": f"{PKG}/urdf/arm.urdf", "arm_joints": [0, 1],
    "tool_link": 1, "tool_offset": 0.05, "marker_to_base": [-0.4, -0.8, 0.05],
    "home": [0.0, 0.3], "max_velocity": [1.0, 1.0], "max_acceleration": [5.0, 5.0],
    "primitives": ["pick_and_place"], "reach": 0.5, "card": "A toy two-joint arm.",
}


# ---- building packages -------------------------------------------------------------------

def box(size: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """A box's 8 corners and 12 triangles, centred on the origin."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return corners * np.asarray(size) / 2, faces


def stl(size: tuple[float, float, float]) -> bytes:
    """A binary STL of a box."""
    vertices, faces = box(size)
    records = np.zeros(len(faces), dtype=[("normal", "<f4", 3), ("v", "<f4", (3, 3)),
                                          ("attr", "<u2")])
    records["v"] = vertices[faces]
    return b"\0" * 80 + np.uint32(len(faces)).tobytes() + records.tobytes()


def obj(size: tuple[float, float, float]) -> bytes:
    """A Wavefront OBJ of a box, with a material library beside it."""
    vertices, faces = box(size)
    lines = ["mtllib base.mtl", *(f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in vertices),
             "usemtl grey", *(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces)]
    return ("\n".join(lines) + "\n").encode()


def png() -> bytes:
    """A small grey texture."""
    from PIL import Image

    out = io.BytesIO()
    Image.new("RGB", (4, 4), (128, 128, 128)).save(out, "PNG")
    return out.getvalue()


def link(name: str, mesh: str, z: float) -> str:
    geometry = f'<geometry><mesh filename="{mesh}"/></geometry>'
    return (f'<link name="{name}"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" '
            f'ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
            f'<visual><origin xyz="0 0 {z}"/>{geometry}</visual>'
            f'<collision><origin xyz="0 0 {z}"/>{geometry}</collision></link>')


def joint(name: str, parent: str, child: str, z: float) -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0 0 {z}"/><axis xyz="0 1 0"/>'
            f'<limit lower="-2" upper="2" effort="10" velocity="1"/></joint>')


def arm_urdf(meshes: tuple[str, str, str] | None = None) -> str:
    """Three links (an OBJ base, two STL segments) and two revolute joints."""
    base, upper, fore = meshes or (f"package://{PKG}/meshes/base.obj",
                                   f"package://{PKG}/meshes/upper.stl",
                                   "../meshes/fore.stl")  # relative to urdf/
    return (f'<?xml version="1.0"?><robot name="toy_arm">{link("base", base, 0.05)}'
            f'{link("upper", upper, 0.15)}{link("fore", fore, 0.15)}'
            f'{joint("shoulder", "base", "upper", 0.1)}{joint("elbow", "upper", "fore", 0.3)}'
            '<gazebo><plugin filename="libgazebo_ros_control.so"/></gazebo></robot>')


ARM_XACRO = f"""<?xml version="1.0"?>
<robot name="toy_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="$(find {PKG})/urdf/parts.xacro"/>
  <xacro:segment name="base" mesh="package://{PKG}/meshes/base.obj" z="0.05"/>
  <xacro:segment name="upper" mesh="$(find {PKG})/meshes/upper.stl" z="0.15"/>
  <xacro:segment name="fore" mesh="file://$(find {PKG})/meshes/fore.stl" z="0.15"/>
  {joint("shoulder", "base", "upper", 0.1)}{joint("elbow", "upper", "fore", 0.3)}
</robot>"""
PARTS_XACRO = """<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="mass" value="${2 * 0.5}"/>
  <xacro:macro name="segment" params="name mesh z">
    <link name="${name}">
      <inertial><mass value="${mass}"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
      <visual><origin xyz="0 0 ${z}"/><geometry><mesh filename="${mesh}"/></geometry></visual>
      <collision><origin xyz="0 0 ${z}"/><geometry><mesh filename="${mesh}"/></geometry>
      </collision>
    </link>
  </xacro:macro>
</robot>"""


def arm_files(urdf: str | None = None) -> dict[str, bytes]:
    """The toy arm's package: package.xml, its URDF and xacro, meshes and a material."""
    return {
        f"{PKG}/package.xml": f"<package format='3'><name>{PKG}</name></package>".encode(),
        f"{PKG}/urdf/arm.urdf": (urdf or arm_urdf()).encode(),
        f"{PKG}/urdf/arm.urdf.xacro": ARM_XACRO.encode(),
        f"{PKG}/urdf/parts.xacro": PARTS_XACRO.encode(),
        f"{PKG}/meshes/base.obj": obj((0.2, 0.2, 0.1)),
        f"{PKG}/meshes/base.mtl": b"newmtl grey\nKd 0.5 0.5 0.5\nmap_Kd -s 1 1 1 grey.png\n",
        f"{PKG}/meshes/grey.png": png(),
        f"{PKG}/meshes/upper.stl": stl((0.06, 0.06, 0.3)),
        f"{PKG}/meshes/fore.stl": stl((0.05, 0.05, 0.3)),
        f"{PKG}/meshes/unused.stl": stl((0.01, 0.01, 0.01)),  # not referenced: not stored
        "README.md": b"A toy arm.\n",
    }


def as_zip(files: dict[str, bytes]) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    return out.getvalue()


def as_tar(files: dict[str, bytes], mode: str = "w:gz") -> bytes:
    out = io.BytesIO()
    with tarfile.open(fileobj=out, mode=mode) as tf:
        for name, data in files.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
    return out.getvalue()


# ---- the package module on its own -------------------------------------------------------

def test_a_package_becomes_one_urdf_with_plain_references():
    found = read_package(as_zip(arm_files()), f"{PKG}/urdf/arm.urdf", max_bytes=1 << 20)
    base, upper, fore = (f"meshes/{PKG}/meshes/{n}" for n in ("base.obj", "upper.stl",
                                                               "fore.stl"))
    assert set(found.files) == {base, upper, fore, f"meshes/{PKG}/meshes/base.mtl",
                                f"meshes/{PKG}/meshes/grey.png"}  # the .obj's material
    assert found.references == {f"package://{PKG}/meshes/base.obj": base,
                                f"package://{PKG}/meshes/upper.stl": upper,
                                "../meshes/fore.stl": fore}
    assert b"package://" not in found.urdf and b"libgazebo_ros_control.so" in found.urdf


def test_xacro_expands_with_find_and_macros_without_ros():
    found = read_package(as_tar(arm_files()), f"{PKG}/urdf/arm.urdf.xacro", max_bytes=1 << 20)
    assert len(found.files) == 5 and b"xacro" not in found.urdf.replace(b"xmlns:xacro", b"")
    assert f"meshes/{PKG}/meshes/fore.stl".encode() in found.urdf
    assert b"/tmp" not in found.urdf and b'<mass value="1.0"' in found.urdf


def test_package_names_come_from_package_xml_then_folders(tmp_path):
    (tmp_path / "a" / "arm").mkdir(parents=True)
    (tmp_path / "b" / "arm").mkdir(parents=True)
    (tmp_path / "b" / "arm" / "package.xml").write_text("<package><name>x</name></package>")
    (tmp_path / "renamed").mkdir()
    (tmp_path / "renamed" / "package.xml").write_text("<package><name>real</name></package>")
    found = package_folders(tmp_path, "upload")
    assert found == {"arm": "b/arm", "x": "b/arm", "a": "a", "b": "b", "renamed": "renamed",
                     "real": "renamed", "upload": ""}


def test_a_stored_package_robot_loads_from_the_store_cache(tmp_path):
    """What a worker on another host does: read the rows, write the cache, load the URDF."""
    from app.store import robots as stored_robots
    from app.store.db import open_database

    found = read_package(as_tar(arm_files()), f"{PKG}/urdf/arm.urdf.xacro", max_bytes=1 << 20)
    db = open_database(f"sqlite:///{tmp_path / 'store.db'}")
    stored_robots.save_robot(db, "toy_arm", {**ARM, "urdf": f"{PKG}/urdf/arm.urdf.xacro"},
                             found.urdf, found.files)
    assert_loads(db, "toy_arm", tmp_path / "cache", joints=2)


def assert_loads(db, name: str, cache: Path, joints: int) -> Path:
    """Load the stored robot `name` from a fresh cache in pybullet: every link has its mesh,
    and the cache holds the URDF and exactly the files it names. The URDF's path."""
    from app.store import robots as stored_robots

    template, urdf = stored_robots.stored_templates(db, cache, name=name)[name]
    assert urdf is not None and Path(urdf).name == f"{name}.urdf"
    named = {m.get("filename") for m in ET.parse(urdf).iter("mesh")}
    assert named and all(n.startswith("meshes/") for n in named), named
    on_disk = {q.relative_to(Path(urdf).parent).as_posix()
               for q in Path(urdf).parent.rglob("*") if q.is_file()}
    assert named <= on_disk and not {n for n in on_disk if "unused" in n or "finger" in n}
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(urdf, useFixedBase=True, physicsClientId=cid)
        assert p.getNumJoints(body, physicsClientId=cid) == joints
        for index in range(-1, joints):
            shapes = p.getCollisionShapeData(body, index, physicsClientId=cid)
            assert shapes and shapes[0][2] == p.GEOM_MESH, (index, shapes)
    finally:
        p.disconnect(physicsClientId=cid)
    return Path(urdf)


# ---- through the API ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="0", ACTFLEX_MAX_ROBOT_PACKAGE_BYTES="4000000",
                          ACTFLEX_ROBOT_DRY_RUN="quick")


def upload(client, template: dict, package: bytes | None = None, name: str = "arm.zip",
           dry_run: bool = False, **extra: tuple):
    files = {"template": ("robot.json", json.dumps(template).encode(), "application/json"),
             **extra}
    if package is not None:
        files["package"] = (name, package, "application/octet-stream")
    return client.post("/api/robots", files=files, params={"dry_run": "true"} if dry_run else {},
                       timeout=300)  # a dry run picks parts at many placements


def iiwa_package() -> dict[str, bytes]:
    """pybullet_data's KUKA iiwa as a ROS package: package:// references, OBJ visuals with
    their materials, STL collisions, and files it does not use."""
    import pybullet_data

    source = Path(pybullet_data.getDataPath()) / "kuka_iiwa"
    urdf = (source / "model.urdf").read_text().replace(
        'filename="meshes/', 'filename="package://iiwa_description/meshes/')
    files = {"iiwa_description/package.xml":
             b"<package format='3'><name>iiwa_description</name></package>",
             "iiwa_description/urdf/model.urdf": urdf.encode()}
    for mesh in sorted((source / "meshes").iterdir()):
        files[f"iiwa_description/meshes/{mesh.name}"] = mesh.read_bytes()
    return files


def test_a_zipped_package_is_validated_stored_and_loads_from_the_store(server, tmp_path):
    from app.store.db import open_database

    kuka = yaml.safe_load((ROOT / "robot_templates" / "kuka_iiwa.yaml").read_text())
    template = {**kuka, "name": "iiwa_package", "urdf": "iiwa_description/urdf/model.urdf"}
    with server.client() as c:
        r = upload(c, template, as_zip(iiwa_package()), "iiwa_description.zip")
        assert r.status_code == 201, r.text
        body = r.json()
        assert body["stored"] is True and body["validation"]["ok"] is True
        assert body["template"]["urdf"] == "iiwa_description/urdf/model.urdf"  # as written
        assert c.get("/api/robots/iiwa_package").json()["urdf"] == template["urdf"]
        for shown in (str(server.tmp_dir), "/tmp/", "site-packages"):
            assert shown not in r.text
    db = open_database(f"sqlite:///{server.db_path}")
    urdf = assert_loads(db, "iiwa_package", tmp_path / "cache", joints=7)
    assert (urdf.parent / "meshes/iiwa_description/meshes/link_0.mtl").is_file()


def test_a_dry_run_reports_and_stores_nothing(server):
    template = {**ARM, "urdf": f"{PKG}/urdf/arm.urdf.xacro"}
    with server.client() as c:
        r = upload(c, template, as_tar(arm_files()), "arm.tar.gz", dry_run=True)
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["name"] == "toy_arm" and body["stored"] is False
        assert body["template"]["urdf"] == template["urdf"]
        report = body["validation"]
        assert {"ok", "robot", "checks", "views", "seconds"} <= set(report)
        assert report["checks"][0] == {"name": "name_free", "ok": True, "suggestion": None,
                                       "detail": "no robot is named 'toy_arm' yet", "data": {}}
        assert all({"name", "ok", "detail", "suggestion", "data"} <= set(check)
                   for check in report["checks"])
        for shown in (str(server.tmp_dir), "/tmp/", "actflex-package"):
            assert shown not in r.text
        assert "toy_arm" not in [x["name"] for x in c.get("/api/robots").json()]
        # A taken name is one more failed check in a dry run, a 409 otherwise.
        panda = yaml.safe_load((ROOT / "robot_templates" / "panda.yaml").read_text())
        taken = upload(c, panda, dry_run=True)
        assert taken.status_code == 200, taken.text
        name_free = taken.json()["validation"]["checks"][0]
        assert name_free["name"] == "name_free" and not name_free["ok"]
        assert taken.json()["validation"]["ok"] is False
        assert upload(c, panda).status_code == 409


def test_an_upload_that_fails_its_checks_lists_them_and_stores_nothing(server):
    with server.client() as c:
        r = upload(c, ARM, as_zip(arm_files()))
        assert r.status_code == 422, r.text
        detail = r.json()["detail"]
        assert detail.startswith("robot 'toy_arm' failed validation: ") and "reach" in detail
        assert "toy_arm" not in [x["name"] for x in c.get("/api/robots").json()]


def symlink_tar() -> bytes:
    out = io.BytesIO()
    with tarfile.open(fileobj=out, mode="w:gz") as tf:
        for name, data in arm_files().items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
        link = tarfile.TarInfo(f"{PKG}/meshes/secret.stl")
        link.type, link.linkname = tarfile.SYMTYPE, "/etc/passwd"
        tf.addfile(link)
    return out.getvalue()


def symlink_zip() -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        for name, data in arm_files().items():
            zf.writestr(name, data)
        info = zipfile.ZipInfo(f"{PKG}/meshes/secret.stl")
        info.external_attr = 0o120777 << 16  # a symbolic link, as Info-ZIP stores one
        zf.writestr(info, "/etc/passwd")
    return out.getvalue()


def with_urdf(urdf: str) -> bytes:
    return as_zip(arm_files(urdf))


BOMB = as_zip({**arm_files(), f"{PKG}/meshes/zeros.bin": bytes(8_000_000)})
REFUSED = {
    "zip slip": (as_zip({**arm_files(), "../evil.txt": b"x"}), "'../evil.txt'", 422,
                 "without '..'"),
    "absolute member": (as_tar({**arm_files(), "/tmp/evil.txt": b"x"}), "'/tmp/evil.txt'",
                        422, "relative paths"),
    "tar symlink": (symlink_tar(), "secret.stl", 422, "links are refused"),
    "zip symlink": (symlink_zip(), "secret.stl", 422, "links are refused"),
    "missing mesh": (with_urdf(arm_urdf((f"package://{PKG}/meshes/base.obj",
                                         f"package://{PKG}/meshes/gone.stl",
                                         "../meshes/fore.stl"))),
                     f"'package://{PKG}/meshes/gone.stl'", 422, "has no file"),
    "unknown package": (with_urdf(arm_urdf(("package://other_pkg/base.obj",) * 3)),
                        "'other_pkg'", 422, "add a folder other_pkg/"),
    "server file": (with_urdf(arm_urdf(("file:///etc/passwd",) * 3)), "'file:///etc/passwd'",
                    422, "package://<package>/<path>"),
    "absolute path": (with_urdf(arm_urdf(("/etc/hostname",) * 3)), "'/etc/hostname'", 422,
                      "relative to itself"),
    "escape": (with_urdf(arm_urdf((f"package://{PKG}/../../etc/passwd",) * 3)),
               "outside the archive", 422, "outside"),
    "mesh format": (with_urdf(arm_urdf((f"package://{PKG}/package.xml",) * 3)), ".xml file",
                    422, "pybullet reads .obj, .stl, .dae"),
    "too large": (BOMB, "more than 4000000 bytes", 413, "max_robot_package_bytes"),
    "not an archive": (b"just some bytes", "not a zip, tar", 422, "archive"),
}


@pytest.mark.parametrize("case", REFUSED, ids=list(REFUSED))
def test_unsafe_or_broken_packages_are_refused_with_the_reason(server, case):
    archive, says, status, hint = REFUSED[case]
    with server.client() as c:
        r = upload(c, ARM, archive)
        assert r.status_code == status, r.text
        detail = r.json()["detail"]
        assert says in detail and hint in detail, detail
        assert "actflex-package" not in detail and str(server.tmp_dir) not in detail


def test_the_description_must_be_in_the_archive_and_named_from_its_root(server):
    with server.client() as c:
        r = upload(c, {**ARM, "urdf": "urdf/arm.urdf"}, as_zip(arm_files()))
        assert r.status_code == 422
        assert f"{PKG}/urdf/arm.urdf, {PKG}/urdf/arm.urdf.xacro" in r.json()["detail"]


def test_a_package_comes_alone(server):
    with server.client() as c:
        r = upload(c, ARM, as_zip(arm_files()),
                   urdf=("arm.urdf", arm_urdf().encode(), "application/xml"))
        assert r.status_code == 422 and "either a package or a urdf" in r.json()["detail"]
        r = upload(c, ARM, as_zip(arm_files()),
                   meshes=("meshes/a.stl", stl((1, 1, 1)), "application/octet-stream"))
        assert r.status_code == 422 and "either a package or a urdf" in r.json()["detail"]


XACRO_REFUSED = {
    "environment": ('<link name="$(env HOME)"/>', "$(env HOME) is not supported"),
    "include outside": ('<xacro:include filename="/etc/hostname"/>', "outside the archive"),
    "yaml outside": ('<link name="${xacro.load_yaml(\'/etc/os-release\')}"/>',
                     "outside the archive"),
    "unknown package": ('<xacro:include filename="$(find nope)/x.xacro"/>',
                        "the archive has no package 'nope'"),
}


@pytest.mark.parametrize("case", XACRO_REFUSED, ids=list(XACRO_REFUSED))
def test_xacro_reads_nothing_of_the_server(server, case):
    body, says = XACRO_REFUSED[case]
    xacro = (f'<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">{body}'
             f'{link("base", "../meshes/upper.stl", 0.0)}</robot>')
    files = {**arm_files(), f"{PKG}/urdf/bad.urdf.xacro": xacro.encode()}
    with server.client() as c:
        r = upload(c, {**ARM, "urdf": f"{PKG}/urdf/bad.urdf.xacro"}, as_zip(files))
        assert r.status_code == 422, r.text
        assert says in r.json()["detail"] and "xacro cannot expand" in r.json()["detail"]
        assert "/root" not in r.text and "actflex-package" not in r.text


def test_settings_name_the_robot_directory(tmp_path):
    """create_app(Settings(robot_dir=X)) reads templates from X (issue 17: no global below the
    API decides it)."""
    from starlette.testclient import TestClient

    from app.config import Settings
    from app.main import create_app

    panda = (ROOT / "robot_templates" / "panda.yaml").read_text()
    (tmp_path / "panda_elsewhere.yaml").write_text(panda.replace("name: panda",
                                                                 "name: panda_elsewhere"))
    settings = Settings(robot_dir=str(tmp_path), workers=0, viser_port=0,
                        database_url=f"sqlite:///{tmp_path / 'store.db'}")
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as c:
        names = [r["name"] for r in c.get("/api/robots").json()]
    assert "panda_elsewhere" in names and "panda" in names
