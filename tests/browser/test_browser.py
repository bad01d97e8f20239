"""The monitor and the 3D view in a real browser (Debian's chromium driven by Playwright): a
job submitted from the form, the 3D view's frames, no request to another host, the form's
refusals, a job link on a narrow screen and the access key."""

from __future__ import annotations

import re
from urllib.parse import urlsplit

from browser_kit import (
    ARTIFACTS,
    FRAME_STATUS,
    LOCAL_HOSTS,
    NARROW,
    WIDE,
    browser,
    open_job,
    page,
    pytestmark,
    server,
    submit_api,
)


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

    # The 3D view is embedded for this job; wait until it has drawn the job's frames (in
    # sight: the opened trace pushes it down, and the browser holds an unseen iframe back).
    page.locator("#viewer").scroll_into_view_if_needed()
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
