"""What the browser tests share: Debian's chromium and how it is launched, where screenshots go,
and the helpers that read a job's page (its badge, a screenshot at two widths, a submission)."""

from __future__ import annotations

import re
from pathlib import Path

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
