"""A hostile corpus against `POST /api/robots?dry_run=true` (a real server on 127.0.0.1 with a
secret planted in its environment): xacro escapes, `$(eval)` and `$(env)`, entity bombs and
external entities, archives that climb out, bombs, meshes that break pybullet, a template naming
files outside the package. Each is refused with a 4xx, writes nothing outside its temporary
folder, stores no robot, and no answer or log line shows the secret."""

from __future__ import annotations

import struct
import uuid
from pathlib import Path

import pytest
from test_robot_packages import ARM, PKG, arm_files, as_tar, as_zip, link, upload

from app.sim.robot_package import read_package

SECRET = f"sk-planted-{uuid.uuid4().hex}"
CANARY = Path("/tmp") / f"actflex-pwned-{uuid.uuid4().hex}"  # what an escape would write
XACRO = f"{PKG}/urdf/bad.urdf.xacro"


ARTIFACT = Path(__file__).resolve().parents[1] / "artifacts" / "hostile_uploads.md"
ANSWERS: list[str] = []


@pytest.fixture(scope="module", autouse=True)
def record_answers():
    """Write each case's answer to tests/artifacts/hostile_uploads.md (for the record)."""
    yield
    ARTIFACT.parent.mkdir(parents=True, exist_ok=True)
    ARTIFACT.write_text("| case | answer | says | wrote outside | secret seen |\n"
                        "|---|---|---|---|---|\n" + "\n".join(ANSWERS) + "\n")


@pytest.fixture(scope="module")
def hostile(server_factory, tmp_path_factory):
    robots = tmp_path_factory.mktemp("robots")
    server = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_MAX_ROBOT_PACKAGE_BYTES="4000000",
                            ACTFLEX_ROBOT_DRY_RUN="quick", ACTFLEX_OPENAI_API_KEY=SECRET,
                            PLANTED_SECRET=SECRET, ACTFLEX_ROBOT_DIR=str(robots))
    return server, robots


def xacro_package(body: str) -> bytes:
    """The toy arm's package plus a xacro description holding `body`."""
    text = (f'<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">{body}'
            f'{link("base", "../meshes/upper.stl", 0.0)}</robot>')
    return as_zip({**arm_files(), XACRO: text.encode()})


def urdf_package(text: str) -> bytes:
    return as_zip({**arm_files(text)})


ESCAPE = ("python.vars(python.type(xacro.load_yaml))['__globals__']['os']"
          f".system('id > {CANARY}')")
LAUGHS = ('<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa">'
          + "".join(f'<!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">'
                    for i in range(8))
          + ']><robot name="&i;"/>')
EXTERNAL = ('<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY x SYSTEM "file:///proc/self/'
            'environ">]><robot name="&x;"><link name="base"/></robot>')


def broken_stl() -> bytes:
    """A binary STL whose header claims two billion triangles it does not have."""
    return b"\0" * 80 + struct.pack("<I", 2_000_000_000) + b"\1" * 100


CASES = {
    # xacro expressions that reached Python's objects through xacro's own eval
    "vars(type(load_yaml)) globals": (xacro_package(f'<link name="${{{ESCAPE}}}"/>'),
                                      "vars is a builtin"),
    "attribute chain": (xacro_package('<link name="${xacro.load_yaml.__globals__}"/>'),
                        "'__globals__'"),
    "__class__ by concatenation": (xacro_package(
        '<link name="${python.getattr(1, \'__cl\' + \'ass__\')}"/>'), "getattr"),
    "str.format": (xacro_package('<link name="${\'%s\'.format(1)}"/>'), "attribute .format"),
    "f-string": (xacro_package('<link name="${f\'abc\'}"/>'), "f-string"),
    "lambda": (xacro_package('<link name="${(lambda: 1)()}"/>'), "lambda"),
    "huge power": (xacro_package('<link name="${9 ** 9 ** 9}"/>'), "power"),
    "load_yaml of /proc": (xacro_package(
        '<link name="${xacro.load_yaml(\'/proc/self/environ\')}"/>'), "outside the archive"),
    "load_yaml climbing out": (xacro_package(
        '<link name="${xacro.load_yaml(\'../../../../../../proc/1/environ\')}"/>'),
        "outside the archive"),
    "$(eval) with builtins": (xacro_package(
        '<link name="$(eval open(\'/proc/self/environ\').read())"/>'), "$(eval ...) is not"),
    "$(env) of the key": (xacro_package('<link name="$(env ACTFLEX_OPENAI_API_KEY)"/>'),
                          "$(env ACTFLEX_OPENAI_API_KEY) is not supported"),
    "xacro entity bomb": (as_zip({**arm_files(), XACRO: LAUGHS.encode()}), "xacro cannot"),
    # the plain URDF read by the service and by pybullet
    "URDF entity bomb": (urdf_package(LAUGHS), ""),
    "URDF external entity": (urdf_package(EXTERNAL), ""),
    # archives
    "zip slip": (as_zip({**arm_files(), "../evil.txt": b"x"}), "without '..'"),
    "absolute member": (as_tar({**arm_files(), "/tmp/evil.txt": b"x"}), "relative paths"),
    "zip bomb": (as_zip({**arm_files(), f"{PKG}/zeros.bin": bytes(50_000_000)}),
                 "more than 4000000 bytes"),
    "mesh that breaks pybullet": (as_zip({**arm_files(), f"{PKG}/meshes/upper.stl":
                                          broken_stl()}), "claims 2000000000 triangles"),
    "xacro with two roots (pybullet crashes)": (xacro_package('<link name="loose"/>'),
                                                "crashed"),
}


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_a_hostile_upload_is_refused_and_reads_nothing(hostile, case):
    server, robots = hostile
    archive, says = CASES[case]
    template = {**ARM, "urdf": XACRO} if case.startswith(("vars", "attribute", "__class__",
                                                          "str.", "f-", "lambda", "huge",
                                                          "load_yaml", "$(", "xacro ")) else ARM
    with server.client() as c:
        r = upload(c, template, archive, dry_run=True)
        assert 400 <= r.status_code < 500, (r.status_code, r.text[:500])
        assert says in r.text, r.text[:500]
        assert SECRET not in r.text
        assert "/root" not in r.text and "actflex-package" not in r.text
        assert "toy_arm" not in [robot["name"] for robot in c.get("/api/robots").json()]
    wrote = CANARY.exists() or list(robots.iterdir()) != []
    detail = str(r.json().get("detail", "")).replace(f"xacro cannot expand {XACRO}: ", "")
    detail = detail.replace(f"{XACRO} ", "")[:120].replace("|", "/").replace("\n", " ")
    ANSWERS.append(f"| {case} | {r.status_code} | {detail} | {'yes' if wrote else 'no'} "
                   f"| {'yes' if SECRET in r.text else 'no'} |")
    assert not CANARY.exists()
    assert list(robots.iterdir()) == []


def test_a_template_naming_a_file_outside_the_package_is_refused(hostile):
    server, _ = hostile
    with server.client() as c:
        for name in ("../../etc/passwd", "/etc/hostname"):
            r = upload(c, {**ARM, "urdf": name}, as_zip(arm_files()), dry_run=True)
            assert r.status_code == 422, r.text
            assert SECRET not in r.text and "root:" not in r.text


def test_a_refusal_names_the_construct_and_its_line(hostile):
    server, _ = hostile
    with server.client() as c:
        r = upload(c, {**ARM, "urdf": XACRO},
                   xacro_package('\n<link name="${python.vars(1)}"/>'), dry_run=True)
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert f"{PKG}/urdf/bad.urdf.xacro line 2" in detail and "python.vars" in detail, detail


def safe_xacro() -> str:
    return ('<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">'
             '<xacro:property name="half" value="${math.pi / 2}"/>'
             '<xacro:property name="n" value="${max(2, len([1, 2, 3])) if half > 1 else 0}"/>'
             + link("base_${n}_${\'%.2f\' % half}_${radians(180) > 3}",
                    "../meshes/upper.stl", 0.0) + '</robot>')


def test_properties_arithmetic_math_and_formats_expand():
    files = {**arm_files(), XACRO: safe_xacro().encode()}
    expanded = read_package(as_zip(files), XACRO, max_bytes=4_000_000).urdf
    assert b'name="base_3_1.57_True"' in expanded


def test_safe_expressions_still_expand_over_http(hostile):
    server, _ = hostile
    files = {**arm_files(), XACRO: safe_xacro().encode()}
    with server.client() as c:
        r = upload(c, {**ARM, "urdf": XACRO}, as_zip(files), dry_run=True)
    assert r.status_code == 200, r.text[:500]  # expanded: a refused expansion is a 422


def test_no_log_line_shows_the_secret(hostile):
    server, _ = hostile
    log = (server.db_path.parent / "server.log").read_text(errors="replace")
    assert SECRET not in log
