"""The robots page in the browser: a robot's dry-run report (the workspace drawn, the
placements served) and the form that dry-runs an uploaded template."""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import urlsplit

from browser_kit import (
    ARTIFACTS,
    LOCAL_HOSTS,
    NARROW,
    WIDE,
    WIDEST,
    browser,
    page,
    pytestmark,
    server,
)


def test_the_robots_page_shows_a_robots_dry_run_report(server, browser):
    """The list, one robot's quick report (checks, both renders, the template explained) and
    the robot at home in the 3D view; screenshots wide and narrow."""
    context = browser.new_context(viewport=WIDE)
    requested: list[str] = []
    context.on("request", lambda request: requested.append(request.url))
    page = context.new_page()
    page.set_default_timeout(60_000)
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        page.goto(f"{server.url}/#robots")
        page.wait_for_selector("tr.robot-row[data-name=panda]")
        assert page.is_hidden("#jobs-view")
        page.check("#robot-quick")  # one placement per product: seconds, not 20
        page.click("tr.robot-row[data-name=panda] a")
        page.wait_for_selector("#robot-report .running:has-text('running the dry run')")
        page.wait_for_selector("#checks", timeout=90_000)
        assert "passes all" in page.text_content("#robot-verdict")
        rows = page.locator("#checks tr.check")
        assert rows.count() >= 9
        assert page.locator("#checks tr.check.failed").count() == 0
        assert "urdf_loads" in page.text_content("#checks")
        # The tool-down workspace drawn from the report: one band line per height, the
        # product and the deposit marked, the frame said; each placement picked, served.
        with server.client() as c:
            derived = c.get("/api/robots/panda/validation", params={"quick": "true"}).json()[
                "validation"]["derived"]
        profile = derived["workspace"]["profile"]
        assert page.locator("#workspace-side line.ws-row").count() == len(profile) > 5
        assert page.locator("#workspace-band").count() == 1
        assert page.locator("#ws-product line").count() == 1
        assert page.locator("#ws-deposit rect").count() == 1
        assert "Base frame, metres" in page.text_content("#workspace-figure figcaption")
        served = [e for entries in derived["placements_served"].values() for e in entries]
        assert page.locator("#placements tbody tr").count() == len(served) == 2  # SB, FB
        assert page.locator("#placements tr.failed").count() == 0
        for image in ("#view-camera", "#view-overview"):  # both renders drawn
            assert page.evaluate(f"document.querySelector('{image}').naturalWidth") > 100
        assert "as the work camera sees it" in page.text_content("#robot-report")
        fields = page.text_content("#template-fields")
        assert "marker_to_base" in fields and "inside the camera image" in fields
        # The view sits below the report, which grows with its checks: a browser holds back an
        # iframe out of sight, so it is scrolled to as a person would.
        page.locator("#robot-viewer").scroll_into_view_if_needed()
        viewer = page.frame_locator("#robot-viewer")
        viewer.get_by_text("Robot panda").first.wait_for(timeout=60_000)
        viewer.get_by_text("at its home joints").first.wait_for(timeout=30_000)
        ARTIFACTS.mkdir(exist_ok=True)
        for tag, size in (("wide", WIDE), ("narrow", NARROW)):
            page.set_viewport_size(size)
            page.evaluate("document.getElementById('robot-report').scrollIntoView()")
            page.wait_for_timeout(800)
            page.screenshot(path=str(ARTIFACTS / f"robots-{tag}.png"))
            if tag == "narrow":  # nothing wider than the screen: no sideways scrolling
                width = page.evaluate("document.documentElement.scrollWidth")
                assert width <= size["width"] + 1, (width, page.evaluate(WIDEST))
        # Back to the jobs: the nav link shows them again.
        page.click("#nav-jobs")
        page.wait_for_selector("#jobs-view", state="visible")
    finally:
        context.close()
    assert errors == []
    hosts = {urlsplit(url).hostname for url in requested if urlsplit(url).scheme in
             ("http", "https", "ws", "wss")}
    assert hosts <= LOCAL_HOSTS, hosts


def test_the_robot_form_dry_runs_a_template_and_says_what_is_wrong(server, page, tmp_path):
    import yaml

    root = Path(__file__).resolve().parents[2]
    panda = yaml.safe_load((root / "robot_templates" / "panda.yaml").read_text())
    broken = tmp_path / "broken.yaml"
    broken.write_text(yaml.safe_dump({**panda, "name": "form_probe", "tool_link": 40}))
    page.goto(f"{server.url}/#robots")
    page.wait_for_selector("tr.robot-row[data-name=panda]")
    page.set_input_files("#robot-template", str(broken))
    page.click("#robot-form button[value=dry]")
    page.wait_for_selector("#checks", timeout=90_000)  # a dry run answers with its report
    assert "fails" in page.text_content("#robot-verdict")
    failed = page.locator("#checks tr.check.failed")
    assert failed.count() == 1 and "tool_link 40" in failed.text_content()
    assert "nothing was stored" in page.text_content("#robot-form-status")
    page.click("#robot-form button[value=upload]")  # stored only once every check passes
    page.wait_for_selector("#robot-report .error")
    message = page.text_content("#robot-report .error")
    assert "failed validation" in message and "tool_link 40" in message
    assert not re.search(r"\b4\d\d\b", message)  # in words, not a status code
    with server.client() as c:
        assert "form_probe" not in [r["name"] for r in c.get("/api/robots").json()]
    assert page.errors == []
