"""The monitor tells one story on every surface, at 420, 1280 and 1920 px: the page's simulated
time against the API's while a step runs, the question banner's status against the badge,
frames that keep their aspect, tables that fit or scroll, the wait after an answer, the
scores tied to their steps, the span timeline, the job list's links, filters and search, and
two jobs side by side. Debian's chromium through Playwright; screenshots of each state at
each width land in tests/artifacts/monitor/ (docs/screenshots/ keeps a set)."""

from __future__ import annotations

import json
import re
import time

import pytest
from browser_kit import ARTIFACTS, WIDEST, browser, pytestmark, submit_api
from support import wait_for_job, wait_until

WIDTHS = (420, 1280, 1920)
SHOTS = ARTIFACTS / "monitor"
READ_S = 1.5  # the page re-reads a running job every second (and its answer takes a moment)
ANSWER_BOUND_S = 5.0  # on a loaded test machine; `actflex bench waits` measures the 1 s goal

# Every step card's frame: its drawn size against its pixels (4:3 for the 640 x 480 camera).
ASPECTS = """() => [...document.querySelectorAll('.step canvas')].filter((c) => c.clientWidth)
  .map((c) => [c.clientWidth / c.clientHeight, c.width / c.height])"""
# Tables whose right edge is past their box's, in a box that does not scroll.
CUT_TABLES = """() => [...document.querySelectorAll('#job table')].filter((t) => {
  const box = t.parentElement;
  const scrolls = ['auto', 'scroll'].includes(getComputedStyle(box).overflowX);
  const past = t.getBoundingClientRect().right > box.getBoundingClientRect().right + 1;
  return t.offsetParent && !scrolls && past;
}).map((t) => t.className)"""


@pytest.fixture(scope="module")
def server(server_factory):
    # Half real time: a step lasts long enough to read the clock while it moves.
    return server_factory(ACTFLEX_WORKERS="1", ACTFLEX_SIM_PACE="0.5")


def shoot(page, state: str) -> None:
    """The page at each width, the job in view; nothing wider than the screen."""
    SHOTS.mkdir(parents=True, exist_ok=True)
    for width in WIDTHS:
        page.set_viewport_size({"width": width, "height": 1000})
        page.evaluate("(document.getElementById('compare').hidden ? document.getElementById('job')"
                      " : document.getElementById('compare')).scrollIntoView()")
        page.wait_for_timeout(300)
        page.screenshot(path=str(SHOTS / f"{state}-{width}.jpg"), quality=70, type="jpeg")
        scroll = page.evaluate("document.documentElement.scrollWidth")
        assert scroll <= width + 1, (state, width, page.evaluate(WIDEST))
        assert page.evaluate(CUT_TABLES) == [], (state, width)
        for drawn, pixels in page.evaluate(ASPECTS):
            assert abs(drawn - pixels) / pixels < 0.03, (state, width, drawn, pixels)
    page.set_viewport_size({"width": 1280, "height": 1000})


def _watched_page(chromium):
    """A 1280 px page with a long default timeout, and the list its script errors go to."""
    page = chromium.new_page(viewport={"width": 1280, "height": 1000})
    page.set_default_timeout(60_000)
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    return page, errors


def page_sim_time(page) -> float:
    return float(re.match(r"([\d.]+)", page.text_content("#job-sim-time")).group(1))


def test_one_story_on_every_surface(server, browser):
    page, errors = _watched_page(browser)
    with server.client() as c:
        drawing = c.get("/api/scenes/SB/cad").content
        job_id = submit_api(c, drawing, scene="SB", robot="panda",
                            scene_options=json.dumps({"missing": ["cell"]}))
        page.goto(f"{server.url}/#job={job_id}")
        page.wait_for_selector(f"#job-id:text('{job_id}')")

        # While step 1 moves, the page's clock is the API's (read each second), not 0.0.
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            job = c.get(f"/api/jobs/{job_id}").json()
            step = (job.get("steps") or [{}])[0]
            if step.get("status") == "running" and step.get("action") and job["sim_time"] > 1:
                first_seen = job["sim_time"]
                break
            time.sleep(0.1)
        page.wait_for_function("() => parseFloat(document.getElementById('job-sim-time')"
                               ".textContent) > 1")
        # The page reads the job each second: it catches up with what the API said (within
        # READ_S on a quiet machine; the bound leaves room for a loaded one) and is never
        # ahead of the API.
        before = c.get(f"/api/jobs/{job_id}").json()["sim_time"]
        page.wait_for_function("t => parseFloat(document.getElementById('job-sim-time')"
                               ".textContent) >= t", arg=round(before, 1) - 0.05,
                               timeout=4 * READ_S * 1000)
        shown = page_sim_time(page)
        now = c.get(f"/api/jobs/{job_id}").json()["sim_time"]
        assert round(before, 1) - 0.05 <= shown <= round(now, 1) + 0.05, (before, shown, now)
        # The clock moves on with the step: each stored batch of frames (about every 0.25 s
        # of wall time while the arm moves; none while it plans) advances it, until the job
        # parks on its question (on a quiet machine it may get there first).
        wait_until(lambda: (j := c.get(f"/api/jobs/{job_id}").json())["sim_time"] > before
                   or j["status"] == "paused", 10.0, "the API's clock to move on with the step")
        assert page.evaluate("document.getElementById('job-progress').value") > 0
        shoot(page, "running")

        # The question: the banner says what the badge says.
        page.wait_for_selector("#prompts .prompt button:text('placed')")
        page.wait_for_function("document.getElementById('job-status').textContent === 'paused'")
        assert c.get(f"/api/jobs/{job_id}").json()["sim_time"] > first_seen  # step 1 moved it
        assert page.text_content("#prompts .prompt-job-status") == page.text_content("#job-status")
        page.click("#steps .step canvas")  # the frame enlarges, at its own size
        page.wait_for_function("document.getElementById('frame-dialog').open")
        page.wait_for_function("document.getElementById('frame-dialog-img').naturalWidth === 640")
        page.keyboard.press("Escape")
        shoot(page, "question")

        # The answer: the arm moves again within the bound, and the banner goes.
        frames = c.get(f"/api/jobs/{job_id}/frames").json()
        answered = time.time()
        page.click("#prompts .prompt button:text('placed')")
        moved = wait_for_motion(c, job_id, frames[-1])
        assert moved - answered < ANSWER_BOUND_S, moved - answered
        job = wait_for_job(c, job_id)
        assert job["status"] == "succeeded", job
        page.wait_for_function("document.getElementById('job-status').textContent === 'succeeded'")
        page.wait_for_selector("#prompts", state="hidden")

        # The scores name the step that moved each part; the timeline has an axis and spans.
        page.wait_for_selector("#scores td:text('step 1: blue lid')")
        page.wait_for_selector("#scores td:text('step 2: green cell')")
        page.wait_for_selector("#span-timeline .span-axis .tick")
        assert page.locator("#span-timeline .span-bar.span-model").count() >= 2
        assert page.locator("#span-timeline .span-bar.span-step").count() == 2
        # The job's model calls in sums by module, from its result.
        page.wait_for_selector("#call-totals table.calls td:text('perception')")
        assert page.locator("#call-totals tr.total td").first.text_content() == "all"
        # Planning and motion beside the model calls: where a job's time goes.
        assert page.locator("#span-timeline .span-bar.span-motion").count() >= 4
        assert page.locator("#span-timeline .span-bar.span-planning").count() >= 1
        shoot(page, "succeeded")

        # A second job, then the list: links, search, filters, and the two side by side.
        other = submit_api(c, drawing, scene="SB", robot="panda")
        assert wait_for_job(c, other)["status"] == "succeeded"
        assert_job_list(page, job_id, other)
        page.check(f"#job-rows tr[data-id='{job_id}'] input[type=checkbox]")
        page.check(f"#job-rows tr[data-id='{other}'] input[type=checkbox]")
        page.click("#job-compare")
        page.wait_for_selector("#compare table.compare th:text('score: all parts')")
        assert page.locator("#compare table.compare tr.differs th:text('job')").count() == 1
        shoot(page, "compare")
    page.close()
    assert errors == []


def assert_job_list(page, job_id: str, other: str) -> None:
    """Both jobs listed with links; the search and the filters narrow the list."""
    page.wait_for_selector(f"#job-rows a.job-link[href='#job={other}']")
    page.fill("#job-filter-q", "no such words")
    page.wait_for_selector("#job-rows td:text('no job matches these filters')")
    page.fill("#job-filter-q", job_id[:6])
    page.wait_for_function("document.querySelectorAll('#job-rows tr.job-row').length === 1")
    assert page.get_attribute("#job-rows tr.job-row", "data-id") == job_id
    page.fill("#job-filter-q", "")
    page.select_option("#job-filter-status", "failed")
    page.wait_for_selector("#job-rows td:text('no job matches these filters')")
    page.select_option("#job-filter-status", "")
    page.wait_for_function("document.querySelectorAll('#job-rows tr.job-row').length === 2")


def wait_for_motion(c, job_id: str, last: dict, timeout: float = 30.0) -> float:
    """The worker's time of the first frame after `last` in which the arm moved."""
    seq, joints = last["seq"], last["joints"]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for frame in c.get(f"/api/jobs/{job_id}/frames", params={"after": seq}).json():
            seq = frame["seq"]
            if max(abs(a - b) for a, b in zip(frame["joints"], joints, strict=False)) > 1e-3:
                return frame["wall"]
            joints = frame["joints"]
        time.sleep(0.05)
    raise AssertionError(f"the arm did not move in {timeout} s after the answer")


def test_a_stop_then_a_cancel_read_as_what_they_are(server, browser):
    page, errors = _watched_page(browser)
    with server.client() as c:
        job_id = submit_api(c, c.get("/api/scenes/SB/cad").content, scene="SB", robot="panda")
        page.goto(f"{server.url}/#job={job_id}")
        page.wait_for_selector("#steps .step .facts td b:text('pick_and_place')")
        # Stop while the arm moves, so that a step is most likely under way when the stop
        # lands (under load the motion may end first: both outcomes are read below).
        frames = c.get(f"/api/jobs/{job_id}/frames").json()
        if frames:
            wait_for_motion(c, job_id, frames[-1])
        page.click("#controls button[data-action=stop]")
        page.wait_for_function("document.getElementById('job-status').textContent === 'paused'")
        page.wait_for_selector("#job-error.note:has-text('safety stop')")
        assert "1 worker run" in page.text_content("#job-meta")  # a pause keeps its claim
        shoot(page, "stopped")
        steps = c.get(f"/api/jobs/{job_id}").json()["steps"]
        # The stop catches the step under way; landing between two steps (a slow worker
        # finished the motion first), it catches none and the next step never starts.
        caught = [s["index"] for s in steps if s["status"] == "stopped"]
        assert len(caught) <= 1, steps
        assert {s["status"] for s in steps} <= {"succeeded", "stopped", "pending"}, steps
        stopped = caught[0] if caught else sum(s["status"] == "succeeded" for s in steps)

        page.click("#controls button[data-action=cancel]")
        page.wait_for_function("document.getElementById('job-status').textContent === 'cancelled'")
        job = c.get(f"/api/jobs/{job_id}").json()
        # The step the stop caught is cancelled; those before it succeeded, those after it
        # never ran.
        assert [s["status"] for s in job["steps"]] == [
            "succeeded" if i < stopped else "cancelled" if i == stopped and caught
            else "not_run" for i in range(len(job["steps"]))], job["steps"]
        # Cancelled is grey and never "failed": not in red, not in the outcome's failures.
        if caught:
            page.wait_for_selector("#steps .step .badge.status-cancelled")
        assert page.locator("#steps .error").count() == 0
        assert "failed" not in page.text_content("#timeline")
        shoot(page, "cancelled")
    page.close()
    assert errors == []
