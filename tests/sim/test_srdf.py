"""A package's SRDF (app/sim/srdf.py): its disable_collisions pairs read at upload into the
template's allowed_contacts, which the self-collision check then skips."""

from __future__ import annotations

import pybullet as p
import pybullet_data
import pytest
import yaml
from test_robot_packages import ROOT, as_zip, iiwa_package, upload

from app.errors import BadInput
from app.sim.link_pairs import link_pairs
from app.sim.robot_package import read_package
from app.sim.srdf import disabled_pairs

SRDF = b"""<?xml version="1.0"?>
<robot name="lbr_iiwa">
  <group name="arm"><chain base_link="lbr_iiwa_link_0" tip_link="lbr_iiwa_link_7"/></group>
  <disable_collisions link1="lbr_iiwa_link_6" link2="lbr_iiwa_link_4" reason="Never"/>
  <disable_collisions link1="lbr_iiwa_link_4" link2="lbr_iiwa_link_6" reason="Never"/>
  <disable_collisions link1="lbr_iiwa_link_2" link2="lbr_iiwa_link_5" reason="Never"/>
  <disable_collisions link1="lbr_iiwa_link_3" link2="lbr_iiwa_link_3" reason="Adjacent"/>
  <disable_collisions link1="lbr_iiwa_link_0" link2="no_such_link" reason="Never"/>
</robot>"""
IIWA_SRDF = "iiwa_description/srdf/iiwa.srdf"


def test_the_disabled_pairs_are_read_sorted_once_each():
    assert disabled_pairs(SRDF) == [("lbr_iiwa_link_4", "lbr_iiwa_link_6"),
                                    ("lbr_iiwa_link_2", "lbr_iiwa_link_5"),
                                    ("lbr_iiwa_link_0", "no_such_link")]
    links = {f"lbr_iiwa_link_{k}" for k in range(8)}
    assert ("lbr_iiwa_link_0", "no_such_link") not in disabled_pairs(SRDF, links)
    with pytest.raises(BadInput, match="not XML"):
        disabled_pairs(b"<robot")
    with pytest.raises(BadInput, match="not <robot>"):
        disabled_pairs(b"<package/>")


def test_the_package_reader_finds_the_srdf_it_is_told_of():
    files = {**iiwa_package(), IIWA_SRDF: SRDF}
    found = read_package(as_zip(files), "iiwa_description/urdf/model.urdf", max_bytes=1 << 24,
                         srdf=IIWA_SRDF)
    assert found.srdf == SRDF
    with pytest.raises(BadInput, match=r"Its SRDF files: iiwa_description/srdf/iiwa\.srdf"):
        read_package(as_zip(files), "iiwa_description/urdf/model.urdf", max_bytes=1 << 24,
                     srdf="iiwa_description/srdf/other.srdf")


def test_the_self_collision_check_skips_the_allowed_pairs():
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(f"{pybullet_data.getDataPath()}/kuka_iiwa/model.urdf",
                          useFixedBase=True, physicsClientId=cid)
        every = {(a, b) for a, b, _ in link_pairs(body, cid)}
        allowed = {(a, b) for a, b, _ in link_pairs(body, cid, disabled_pairs(SRDF))}
    finally:
        p.disconnect(cid)
    # Links 2 and 5 and links 4 and 6 (pybullet's indices 1 and 4, 3 and 5: -1 is link 0)
    # are left out, no more.
    assert every - allowed == {(1, 4), (3, 5)}


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="0", ACTFLEX_MAX_ROBOT_PACKAGE_BYTES="4000000",
                          ACTFLEX_ROBOT_DRY_RUN="quick")


def test_an_upload_naming_its_srdf_stores_the_pairs_as_allowed_contacts(server):
    kuka = yaml.safe_load((ROOT / "robot_templates" / "kuka_iiwa.yaml").read_text())
    template = {**kuka, "name": "iiwa_srdf", "urdf": "iiwa_description/urdf/model.urdf",
                "srdf": IIWA_SRDF}
    package = as_zip({**iiwa_package(), IIWA_SRDF: SRDF})
    with server.client() as c:
        r = upload(c, template, package, "iiwa_description.zip", dry_run=True)
        assert r.status_code == 200, r.text
        shown = r.json()["template"]
        assert shown.get("srdf") is None
        assert [tuple(pair) for pair in shown["allowed_contacts"]] == disabled_pairs(SRDF)
        missing = upload(c, {**template, "srdf": "iiwa_description/srdf/none.srdf"}, package,
                         "iiwa_description.zip", dry_run=True)
        assert missing.status_code == 422 and "Its SRDF files" in missing.text
        alone = upload(c, {**kuka, "name": "iiwa_srdf2", "srdf": IIWA_SRDF}, dry_run=True)
        assert alone.status_code == 422 and "upload the package with it" in alone.text
