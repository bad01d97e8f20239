"""The monitor and the 3D view in a real browser: Debian's chromium driven by Playwright.

Playwright never downloads a browser here: it launches the system's /usr/bin/chromium (the
Makefile installs it when missing). The screenshot lands in tests/artifacts/ (git-ignored).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

playwright = pytest.importorskip("playwright.sync_api")

CHROMIUM = Path("/usr/bin/chromium")
# Without the background-networking flags Chromium's own connections are refused here and it
# stalls; the rest keep a headless run quiet and bounded.
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
FRAME_STATUS = re.compile(r"frame (\d+) of (\d+)")

# `make test` installs chromium and sets ACTFLEX_REQUIRE_BROWSER=1, so there a missing browser
# fails the suite instead of skipping these tests; a bare `pytest` elsewhere skips them.
if os.environ.get("ACTFLEX_REQUIRE_BROWSER") == "1" and not CHROMIUM.exists():
    raise RuntimeError(f"ACTFLEX_REQUIRE_BROWSER=1 but {CHROMIUM} is missing")
pytestmark = pytest.mark.skipif(not CHROMIUM.exists(),
                                reason="needs Debian's chromium (make test installs it)")


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="1")


@pytest.fixture(scope="module")
def browser():
    with playwright.sync_playwright() as pw:
        instance = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield instance
        instance.close()


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    page.set_default_timeout(60_000)
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.errors = errors
    yield page
    context.close()


def test_a_job_submitted_from_the_form_succeeds_on_the_page(server, page):
    page.goto(server.url)
    page.wait_for_selector("#robot option[value=panda]", state="attached")
    page.select_option("#robot", "panda")
    page.select_option("#scene", "SB")
    page.click("#start")  # no file chosen: the product's own drawing is uploaded

    page.wait_for_selector("#job-status.status-succeeded", timeout=90_000)
    job_id = page.text_content("#job-id")
    with server.client() as c:
        job = c.get(f"/api/jobs/{job_id}").json()
    assert job["status"] == "succeeded" and job["scene"] == "SB" and job["robot"] == "panda"
    # The page shows what the job did: every step, its camera frame, path and the scores.
    page.wait_for_selector("#steps .step:nth-child(2) .path")
    assert page.locator("#steps .step").count() == len(job["steps"]) == 2
    assert page.locator("#timeline li.status-succeeded").count() == 2
    assert "lid" in page.text_content("#steps .step:first-child")
    assert "cells + case" in page.text_content("#scores")
    # Every event arrived once: as many received as the last seq (seqs count from 1).
    page.wait_for_selector("#conn.ended")
    received, last = re.search(r"\((\d+), last #(\d+)\)",
                               page.text_content("#event-count")).groups()
    assert received == last and int(last) > 10
    # The job list follows on its own: the new job is listed as succeeded.
    page.wait_for_selector(f"tr.job-row[data-id='{job_id}'] .status-succeeded")

    # Open the first trace entry: the goal module's prompt and answer, with a link to the row.
    first = page.locator(".trace-entry").first
    first.locator("summary").click()
    body = first.locator(".trace-body")
    body.wait_for()
    assert "exploded" in body.text_content().lower()
    call_id = first.get_attribute("data-id")
    link = body.locator(f"a[href='/api/traces/{call_id}']")
    assert link.count() == 1
    trace_row = page.request.get(f"{server.url}/api/traces/{call_id}").json()
    assert trace_row["module"] == "goal" and trace_row["prompt"] in body.text_content()

    # The 3D view is embedded for this job; wait until it has drawn the job's frames.
    viewer = page.frame_locator("#viewer")
    viewer.get_by_text(f"Job {job_id[:8]}").first.wait_for(timeout=60_000)
    viewer.get_by_text(FRAME_STATUS).first.wait_for(timeout=60_000)

    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "monitor.png"
    # A viewport as tall as the page instead of full_page=True: Chromium's full-page capture
    # leaves the WebGL iframe blank, a plain capture of a tall viewport keeps it.
    height = page.evaluate("document.documentElement.scrollHeight")
    page.set_viewport_size({"width": 1400, "height": min(height, 6000)})
    page.wait_for_timeout(1500)
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 50_000
    assert page.errors == []


def test_the_3d_view_receives_the_scene_frames_of_a_job(server, browser, sb_drawing):
    with server.client() as c:
        info = c.get("/api/viewer").json()
        assert info["enabled"] and info["port"]
        response = c.post("/api/jobs", data={"task": "Disassemble the battery pack",
                                             "robot": "panda", "scene": "SB"},
                          files={"cad_image": ("sb.png", sb_drawing, "image/png")})
        job_id = response.json()["id"]
        port, path = info["port"], info["job_path"]
        page = browser.new_page(viewport={"width": 1000, "height": 640})
        try:
            # Opened while the job is queued or running: frames must arrive as it goes.
            page.goto(f"http://127.0.0.1:{port}/?websocket=ws://127.0.0.1:{port}{path}{job_id}")
            page.get_by_text(f"Job {job_id[:8]}").first.wait_for(timeout=60_000)
            assert page.locator("canvas").count() >= 1
            status = page.get_by_text(FRAME_STATUS).first
            status.wait_for(timeout=60_000)
            seen: list[int] = []  # N of "frame i of N", as the page showed it

            def frames_shown() -> int:
                match = FRAME_STATUS.search(status.text_content() or "")
                if match and (not seen or seen[-1] != int(match.group(2))):
                    seen.append(int(match.group(2)))
                return seen[-1] if seen else 0

            for _ in range(300):  # watch while the job runs (at most ~90 s)
                frames_shown()
                job = c.get(f"/api/jobs/{job_id}").json()
                if job["status"] in ("succeeded", "failed", "cancelled"):
                    break
                page.wait_for_timeout(300)
            assert job["status"] == "succeeded", (job["reason"], job["error"])
            stored = c.get(f"/api/jobs/{job_id}/frames").json()
            assert len(stored) > 20
            # Every frame the worker stored reaches the browser: "frame i of N" with N all.
            for _ in range(150):
                if frames_shown() == len(stored):
                    break
                page.wait_for_timeout(200)
            assert seen and seen[-1] == len(stored), (seen, len(stored))
            assert seen == sorted(seen)
        finally:
            page.close()
