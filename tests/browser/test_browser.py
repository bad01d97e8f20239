"""The monitor and the 3D view in a real browser: Debian's chromium driven by Playwright.

Playwright never downloads a browser here: it launches the system's /usr/bin/chromium (the
Makefile installs it when missing). The screenshot lands in tests/artifacts/ (git-ignored).
"""

from __future__ import annotations

import io
import json
import os
import re
import statistics
import time
from pathlib import Path
from urllib.parse import urlsplit

import pytest

playwright = pytest.importorskip("playwright.sync_api")

CHROMIUM = Path("/usr/bin/chromium")
# Without the background-networking flags Chromium's own connections are refused here and it
# stalls; the rest keep a headless run quiet and bounded.
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
FRAME_STATUS = re.compile(r"frame (\d+) of (\d+)")
LOCAL_HOSTS = {"127.0.0.1", "localhost", "[::1]", "::1"}
WIDE, NARROW = {"width": 1920, "height": 1080}, {"width": 400, "height": 900}
TERMINAL = ("succeeded", "failed", "cancelled")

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


# ---- every page stays on this machine ------------------------------------------------------


def test_no_page_requests_another_host(server, browser):
    """The monitor, both API docs pages and the 3D view load nothing from another host."""
    context = browser.new_context(viewport=WIDE)
    requested: list[str] = []
    context.on("request", lambda request: requested.append(request.url))
    page = context.new_page()
    try:
        page.goto(server.url)
        page.wait_for_selector("#robot option[value=panda]", state="attached")
        page.goto(f"{server.url}/docs")
        page.get_by_text("ACT-FLEX").first.wait_for(timeout=30_000)  # Swagger UI rendered
        assert page.locator(".swagger-ui .opblock").count() > 10
        page.goto(f"{server.url}/redoc")
        page.locator(".api-content h1:has-text('ACT-FLEX')").wait_for(timeout=30_000)  # ReDoc
        assert page.locator(".menu-content li").count() > 10
        with server.client() as c:
            info = c.get("/api/viewer").json()
        page.goto(f"http://127.0.0.1:{info['port']}/")
        page.locator("canvas").first.wait_for(timeout=30_000)
        page.wait_for_timeout(1500)
    finally:
        context.close()
    hosts = {urlsplit(url).hostname for url in requested if urlsplit(url).scheme in
             ("http", "https", "ws", "wss")}
    assert requested and hosts <= LOCAL_HOSTS, sorted(
        url for url in requested if urlsplit(url).hostname not in LOCAL_HOSTS)


# ---- every state of a job, as a person sees it (real-time pace) ------------------------------


@pytest.fixture(scope="module")
def live_server(server_factory):
    """A cell that runs in real time, as someone watching it would have it."""
    return server_factory(ACTFLEX_WORKERS="1", ACTFLEX_SIM_PACE="1")


# The elements that stick out past the right edge (for the message when the layout overflows).
WIDEST = """() => [...document.querySelectorAll('body *')]
  .filter((e) => e.getBoundingClientRect().right > window.innerWidth + 1)
  .filter((e) => { for (let a = e.parentElement; a; a = a.parentElement) {
    if (getComputedStyle(a).overflowX !== "visible") return false; } return true; })
  .slice(0, 6)
  .map((e) => `${e.tagName}#${e.id}.${e.className}: ${e.getBoundingClientRect().right}`)"""


def snap(page, name: str) -> None:
    """Screenshots of the job as it is now, wide (1920 px) and narrow (400 px)."""
    ARTIFACTS.mkdir(exist_ok=True)
    for tag, size in (("wide", WIDE), ("narrow", NARROW)):
        page.set_viewport_size(size)
        page.locator("#job").scroll_into_view_if_needed()
        page.evaluate("document.getElementById('job').scrollIntoView()")
        page.wait_for_timeout(400)
        page.screenshot(path=str(ARTIFACTS / f"{name}-{tag}.png"))
        if tag == "narrow":  # nothing wider than the screen: no sideways scrolling
            width = page.evaluate("document.documentElement.scrollWidth")
            assert width <= size["width"] + 1, (name, width, page.evaluate(WIDEST))
    page.set_viewport_size(WIDE)


def open_job(page, server, job_id: str) -> None:
    page.goto(f"{server.url}/#job={job_id}")
    page.wait_for_selector(f"#job-id:text('{job_id}')")


def badge(page) -> str:
    return page.text_content("#job-status") or ""


def wait_badge(page, pattern: str, timeout: float = 60_000) -> None:
    page.wait_for_function(
        "re => new RegExp(re).test(document.getElementById('job-status').textContent)",
        arg=pattern, timeout=timeout)


def submit_api(c, drawing: bytes, **form) -> str:
    response = c.post("/api/jobs", data={"task": "Disassemble the battery pack", **form},
                      files={"cad_image": ("sb.png", drawing, "image/png")})
    assert response.status_code == 202, response.text
    return response.json()["id"]


# Read in the 3D view's own page: the status line and the browser's clock at that instant.
READ_STATUS = """() => {
  const m = document.body.innerText.match(/frame (\\d+) of \\d+[^\\n]*/);
  return [m ? m[0] : "", Date.now() / 1000];
}"""


MOVING_GAP_S = 0.3  # frames closer than this in wall time: the worker was recording (moving)


def measure_lag(page, c, job_id: str, samples: int = 25, timeout: float = 40) -> list[float]:
    """How far behind the worker the embedded 3D view is while the arm moves: for the frame it
    shows, the time since the worker recorded it (both clocks are this machine's).

    A reading counts only if the worker recorded frames without a pause from the frame shown
    up to the reading: while it decodes or perceives there is nothing newer to show, and the
    first reading after such a pause would charge the view with the pause itself."""
    page.frame_locator("#viewer").get_by_text(FRAME_STATUS).first.wait_for(timeout=60_000)
    viewer = page.query_selector("#viewer").content_frame()
    lags: list[float] = []
    end = time.monotonic() + timeout
    while len(lags) < samples and time.monotonic() < end:
        text, seen = viewer.evaluate(READ_STATUS)
        match = FRAME_STATUS.search(text)
        if match and "live" in text:
            seq = int(match.group(1))
            rows = c.get(f"/api/jobs/{job_id}/frames", params={"after": seq - 1}).json()
            # The frame shown and every frame the worker recorded after it, up to the reading.
            walls = [r["wall"] for r in rows if r["wall"] <= seen]
            if rows and rows[0]["seq"] == seq and walls and walls[0] == rows[0]["wall"]:
                gaps = [b - a for a, b in zip(walls, walls[1:], strict=False)]
                if max([seen - walls[-1], *gaps]) < MOVING_GAP_S:
                    lags.append(seen - walls[0])
        page.wait_for_timeout(100)
    return lags


def test_running_stopped_paused_cancelled_and_a_live_view_that_keeps_up(live_server, browser):
    page = browser.new_page(viewport=WIDE)
    page.set_default_timeout(60_000)
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        with live_server.client() as c:
            # FB: five steps (four green cells), long enough at real-time pace to act on.
            job_id = submit_api(c, c.get("/api/scenes/FB/cad").content, scene="FB")
            open_job(page, live_server, job_id)
            wait_badge(page, "^running")
            lags = measure_lag(page, c, job_id)
            assert len(lags) >= 15, lags
            ordered = sorted(lags)
            median, p90 = statistics.median(lags), ordered[int(0.9 * (len(lags) - 1))]
            ARTIFACTS.mkdir(exist_ok=True)
            load = os.getloadavg()[0] / (os.cpu_count() or 1)
            (ARTIFACTS / "live-lag.json").write_text(json.dumps(
                {"samples": len(lags), "median_s": round(median, 3), "p90_s": round(p90, 3),
                 "max_s": round(ordered[-1], 3), "load_per_core": round(load, 2),
                 "viewer": page.get_attribute("#viewer", "src"),
                 "lags_s": [round(v, 3) for v in lags]}))
            print(f"live view lag at pace 1: median {median:.3f} s, p90 {p90:.3f} s, "
                  f"max {ordered[-1]:.3f} s over {len(lags)} samples (load {load:.1f} per core)")
            # The target. Measured medians were 0.19-0.23 s at a load of 5-6 per core
            # on two cores with software WebGL (live-lag.json keeps each run's figures): each
            # frame is stored as it is recorded, the viewer sees it within 25 ms, and a
            # software-rendering browser draws the view at a quarter of its pixels.
            assert median <= 0.5, (load, lags)
            # Parts that share a name are told apart: "green cell 1" ... "green cell 4".
            page.wait_for_selector("#timeline li:has-text('green cell 2')")
            snap(page, "running")

            # Safety stop: acknowledged at once, saying what it waits for.
            page.click("#controls button[data-action=stop]")
            assert "safety stop requested" in page.text_content("#control-status")
            wait_badge(page, "^paused")
            page.wait_for_selector("#job-error.note:has-text('safety stop')")
            assert page.locator("#job-error.error").count() == 0  # a pause is not an error
            viewer = page.frame_locator("#viewer")
            viewer.get_by_text("job paused, safety_stop").first.wait_for(timeout=10_000)
            snap(page, "stopped")

            page.click("#controls button[data-action=resume]")
            wait_badge(page, "^(queued|running)")
            wait_badge(page, "^running")
            page.click("#controls button[data-action=pause]")
            assert "pause requested: waits for the current step to end" in page.text_content(
                "#control-status")
            wait_badge(page, "^paused")
            page.wait_for_selector("#job-error.note:has-text('paused by user')")
            job = c.get(f"/api/jobs/{job_id}").json()
            assert job["status"] == "paused" and job["requests"] == []
            snap(page, "paused")

            page.click("#controls button[data-action=cancel]")
            wait_badge(page, "^cancelled")
            job = c.get(f"/api/jobs/{job_id}").json()
            # Steps the cancelled job never ran say so; none is left pending or running (a
            # step that ran may have ended either way: on a loaded machine a plan can time out;
            # one the pause caught before it finished, e.g. still resuming, is `cancelled`).
            unrun = [s for s in job["steps"] if s["status"] == "not_run"]
            ended = ("succeeded", "failed", "skipped", "not_run", "cancelled")
            assert unrun and all(s["status"] in ended for s in job["steps"]), \
                [(s["index"], s["status"], s.get("reason")) for s in job["steps"]]
            page.wait_for_selector("#timeline li.status-not_run")
            assert "pending" not in page.text_content("#timeline")
            page.wait_for_function("!document.getElementById('control-status').textContent")
            snap(page, "cancelled")
        assert errors == []
    finally:
        page.close()


def test_prompt_then_skip_reads_as_a_partial_success(live_server, browser):
    page = browser.new_page(viewport=WIDE)
    page.set_default_timeout(60_000)
    try:
        page.goto(live_server.url)
        page.wait_for_selector("#scene option[value=SB]", state="attached")
        page.select_option("#scene", "SB")
        page.fill("input[name=missing]", "cell")
        page.click("#start")
        page.wait_for_selector("#job-id:not(:empty)")
        assert page.input_value("input[name=missing]") == ""  # cleared for the next job
        page.wait_for_selector(".prompt button:has-text('skip')", timeout=90_000)
        assert "green cell" in page.text_content(".prompt")
        snap(page, "prompt")
        page.click(".prompt button:has-text('skip')")
        page.wait_for_selector("#prompt-note:has-text('the job goes on without this step')")
        wait_badge(page, r"^succeeded \(partial\)", timeout=90_000)
        assert page.locator("#job-status.status-partial").count() == 1
        assert page.locator("#job-status.status-succeeded").count() == 0
        page.wait_for_selector("#outcome:has-text('skipped')")
        assert "skipped by human" in page.text_content("#outcome")
        page.wait_for_selector("#scores td:has-text('n/a')")
        job_id = page.text_content("#job-id")
        page.wait_for_selector(f"tr.job-row[data-id='{job_id}'] .status-partial")
        snap(page, "partial")
    finally:
        page.close()


def test_a_failed_job_shows_its_error_in_red(live_server, browser):
    from PIL import Image

    blank = io.BytesIO()
    Image.new("RGB", (320, 240), "white").save(blank, "PNG")  # no parts to decode
    page = browser.new_page(viewport=WIDE)
    page.set_default_timeout(60_000)
    try:
        with live_server.client() as c:
            job_id = submit_api(c, blank.getvalue())
            open_job(page, live_server, job_id)
            wait_badge(page, "^failed", timeout=90_000)
        page.wait_for_selector("#job-error.error:has-text('failed')")
        snap(page, "failed")
    finally:
        page.close()


def test_the_form_refuses_bad_input_before_uploading(server, page, tmp_path):
    page.goto(server.url)
    page.wait_for_selector("#scene option[value=SB]", state="attached")
    page.select_option("#scene", "SB")
    with server.client() as c:
        before = len(c.get("/api/jobs").json())
    not_an_image = tmp_path / "drawing.png"
    not_an_image.write_text("not a drawing")
    page.set_input_files("#cad-file", str(not_an_image))
    page.click("#start")
    page.wait_for_selector("#submit-status.error")
    assert "must be a PNG or JPEG" in page.text_content("#submit-status")
    page.set_input_files("#cad-file", [])
    page.fill("input[name=px]", "0.5")
    page.fill("input[name=missing]", "sandwich")
    page.click("#start")
    page.wait_for_selector("#submit-status.error:has-text('placement x')")
    message = page.text_content("#submit-status")
    assert "within -0.3 .. 0.3 m" in message and "valid: cell, lid" in message
    assert not re.search(r"\b4\d\d:", message)  # words, not a raw status code
    with server.client() as c:
        assert len(c.get("/api/jobs").json()) == before  # nothing was sent


def test_a_job_link_opens_scrolled_to_the_job_on_a_narrow_screen(server, browser, sb_drawing):
    with server.client() as c:
        job_id = submit_api(c, sb_drawing)
    page = browser.new_page(viewport=NARROW)
    try:
        open_job(page, server, job_id)
        page.wait_for_timeout(500)
        top = page.evaluate("document.getElementById('job').getBoundingClientRect().top")
        assert -5 <= top <= 60, top
    finally:
        page.close()


def test_the_monitor_asks_for_a_key_and_keeps_it_for_the_session(server_factory, browser):
    from app.store import keys
    from app.store.db import open_database

    keyed = server_factory(ACTFLEX_WORKERS="0")
    db = open_database(f"sqlite:///{keyed.db_path}")
    key = keys.create_key(db, "browser-op", "operator")
    db.dispose()
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    page.set_default_timeout(60_000)
    try:
        page.goto(keyed.url)
        page.wait_for_selector("#login[open]")
        page.fill("#login-key", "afx_not-a-key")
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#login-error:has-text('unknown')")
        page.fill("#login-key", key)
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#robot option[value=panda]", state="attached")
        assert "browser-op (operator)" in page.text_content("#who")
        assert not page.is_visible("#login")
        # The key lives in an HttpOnly cookie: scripts cannot read it, a reload keeps it.
        assert key not in page.evaluate("document.cookie + JSON.stringify(sessionStorage)")
        page.reload()
        page.wait_for_selector("#robot option[value=panda]", state="attached")
        assert not page.is_visible("#login")
    finally:
        context.close()


# ---- the robots page ------------------------------------------------------------------------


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


def test_steps_the_camera_added_are_marked_in_the_plan(server_factory, browser):
    """A goal model that decodes one cell where DB has two: the plan shows the step the camera
    added, and the job reads as a plain success because the final look saw the task done."""
    from app.bench.fake_models import FakeModelServer, Faults

    fake = FakeModelServer("openai", faults=Faults(plan_copies=1)).start()
    server = server_factory(ACTFLEX_WORKERS="1", ACTFLEX_OPENAI_BASE_URL=fake.url)
    page = browser.new_page(viewport=WIDE)
    page.set_default_timeout(60_000)
    try:
        with server.client() as c:
            job_id = submit_api(c, c.get("/api/scenes/DB/cad").content, scene="DB",
                                models=json.dumps({"goal": "openai:fake"}))
            open_job(page, server, job_id)
            wait_badge(page, "^succeeded$", timeout=120_000)
            added = page.locator("#plan li:has(.chip.added)")
            assert added.count() == 1
            assert "added from the camera" in added.first.text_content()
            assert page.locator("#outcome").is_hidden()  # a plain success: nothing left
            job = c.get(f"/api/jobs/{job_id}").json()
            assert job["plan"]["added_from_camera"] == [2] and len(job["steps"]) == 3
        snap(page, "added-from-camera")
    finally:
        page.close()
        fake.stop()
