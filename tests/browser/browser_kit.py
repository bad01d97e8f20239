"""What the browser tests share: Debian's chromium and how it is launched (the fixtures a test
module imports: `browser`, `page`, `server`, `live_server`, and `pytestmark`, which skips
without chromium), where screenshots go, and the helpers that read a job's page.

Playwright never downloads a browser here: it launches the system's /usr/bin/chromium (the
Makefile installs it when missing). Screenshots land in tests/artifacts/ (git-ignored)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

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


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="1")


@pytest.fixture(scope="module")
def live_server(server_factory):
    """A cell that runs in real time, as someone watching it would have it."""
    return server_factory(ACTFLEX_WORKERS="1", ACTFLEX_SIM_PACE="1")


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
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
