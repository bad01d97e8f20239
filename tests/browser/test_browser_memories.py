"""The monitor's memories page in a real browser: the list, its search, deleting a memory and
the link to the job a memory came from; screenshots wide and narrow in tests/artifacts/."""

from __future__ import annotations

import re

import pytest
from browser_kit import ARTIFACTS, NARROW, WIDE, WIDEST, browser, page, pytestmark

from app.store import keys
from app.store import memory as store
from app.store import queries as q
from app.store.db import open_database

SB = ["blue lid", "gray case", "green cell"]
# The browser and its pages as the monitor's own tests have them (Debian's chromium).


@pytest.fixture(scope="module")
def server(server_factory):
    # No workers: the jobs the memories point at stay queued, nothing runs.
    return server_factory(ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0")


def remember(server) -> tuple[str, list[int]]:
    """Three experiences of one job straight into the server's store: its job id and their ids."""
    db = open_database(f"sqlite:///{server.db_path}")
    try:
        job = q.create_job(db, cad_bytes=b"x", media_type="image/png", task="t", robot="panda",
                           scene="SB", placement={}, models={})
        common = {"job_id": job.id, "robot": "panda", "signature": SB, "product": ", ".join(SB)}
        lid = store.add_experience(
            db, step_index=0, part_name="lid", part_color="blue", part_type="lid",
            step_text="Remove the blue lid", status="succeeded", grip_offset=[0.38, 0.0],
            grip_offset_m=[0.021, 0.0],
            failed_grips=[{"reason": "grip_failed", "message": "the cup leaked on part 'lid'"}],
            **common)
        cell = store.add_experience(
            db, step_index=1, part_name="cell", part_color="green", part_type="cell",
            step_text="Remove the green cell", status="succeeded", grip_offset=[0.0, 0.0],
            **common)
        case = store.add_experience(
            db, step_index=2, part_name="case", part_color="gray", step_text="Lift the case",
            status="skipped", reason="human_skipped", answer="skip", **common)
        return job.id, [lid.id, cell.id, case.id]
    finally:
        db.dispose()


def test_the_memories_page_lists_searches_deletes_and_links_to_the_job(server, page):
    page.set_viewport_size(WIDE)
    page.set_default_timeout(10_000)
    page.goto(f"{server.url}/#memories")
    page.wait_for_selector("#memory-empty:has-text('No memories yet')")
    assert page.is_hidden("#jobs-view") and page.is_hidden("#robots-view")
    assert "current" in page.get_attribute("#nav-memories", "class")

    job_id, (lid, cell, case) = remember(server)
    page.reload()
    rows = page.locator("tr.memory-row")
    rows.first.wait_for()
    # Newest first, each with the job it came from.
    assert [int(rows.nth(i).get_attribute("data-id")) for i in range(3)] == [case, cell, lid]
    # (The hidden job list links the same job once it has refreshed: only the rows count.)
    assert page.locator(f"tr.memory-row a.job-link[href='#job={job_id}']").count() == 3
    lid_row = page.locator(f"tr.memory-row[data-id='{lid}']").text_content()
    assert "Remove the blue lid" in lid_row and "grip failed" in lid_row
    assert "(0.38, 0.00)" in lid_row
    case_row = page.locator(f"tr.memory-row[data-id='{case}']").text_content()
    assert "human skipped" in case_row and "skip" in case_row and "none sealed" in case_row

    # Every row's product names the green cell; only one step lifts.
    page.fill("#memory-search", "lift")  # debounced: one request once typing stops
    page.wait_for_function("document.querySelectorAll('tr.memory-row').length === 1")
    assert rows.first.get_attribute("data-id") == str(case)
    # Every row's product signature names the lid too: the search reads the part, not that.
    page.fill("#memory-search", "lid")
    page.wait_for_selector(f"tr.memory-row[data-id='{lid}']")
    page.wait_for_function("document.querySelectorAll('tr.memory-row').length === 1")
    assert rows.first.get_attribute("data-id") == str(lid)
    page.fill("#memory-search", "no such part")
    page.wait_for_selector("#memory-empty:has-text('No memories match')")
    page.fill("#memory-search", "")
    page.wait_for_function("document.querySelectorAll('tr.memory-row').length === 3")

    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "memories-wide.png"))
    page.set_viewport_size(NARROW)
    page.wait_for_timeout(300)
    page.screenshot(path=str(ARTIFACTS / "memories-narrow.png"), full_page=True)
    width = page.evaluate("document.documentElement.scrollWidth")
    assert width <= NARROW["width"] + 1, (width, page.evaluate(WIDEST))
    page.set_viewport_size(WIDE)

    # Delete asks first: dismissed, nothing goes; accepted, the row and the memory go.
    page.once("dialog", lambda dialog: dialog.dismiss())
    page.click(f"tr.memory-row[data-id='{cell}'] button.forget")
    page.wait_for_timeout(300)
    assert rows.count() == 3
    page.once("dialog", lambda dialog: dialog.accept())
    page.click(f"tr.memory-row[data-id='{cell}'] button.forget")
    page.wait_for_selector("#memory-status:has-text('Deleted the memory of green cell')")
    assert rows.count() == 2
    with server.client() as c:
        assert [m["id"] for m in c.get("/api/memories").json()] == [case, lid]
        assert c.get(f"/api/memories/{cell}").status_code == 404

    # The job link opens that job on the jobs page.
    page.click(f"tr.memory-row[data-id='{lid}'] a.job-link")
    page.wait_for_selector("#jobs-view", state="visible")
    page.wait_for_selector(f"#job-id:has-text('{job_id}')")
    assert page.is_hidden("#memories-view")
    assert page.errors == []


def test_the_memories_page_says_in_the_page_when_the_list_is_unavailable(server, page):
    page.route(re.compile(r"/api/memories\?"), lambda route: route.fulfill(
        status=500, content_type="application/json", body='{"detail": "the store is down"}'))
    page.goto(f"{server.url}/#memories")
    page.wait_for_selector("#memory-status .error:has-text('the store is down')")
    assert page.locator("tr.memory-row").count() == 0
    assert page.errors == []


def test_an_operator_signs_in_sees_the_memories_and_is_told_why_it_cannot_delete(
        server_factory, page):
    keyed = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0")
    db = open_database(f"sqlite:///{keyed.db_path}")
    try:
        key = keys.create_key(db, "browser-op", "operator")
    finally:
        db.dispose()
    _, (lid, _cell, _case) = remember(keyed)
    page.set_default_timeout(10_000)
    page.goto(f"{keyed.url}/#memories")
    page.wait_for_selector("#login[open]")
    page.fill("#login-key", key)
    page.click("#login-form button[type=submit]")
    page.wait_for_selector(f"tr.memory-row[data-id='{lid}']")
    page.once("dialog", lambda dialog: dialog.accept())
    page.click(f"tr.memory-row[data-id='{lid}'] button.forget")
    page.wait_for_selector("#memory-status .error:has-text('Not deleted')")
    assert "needs admin" in page.text_content("#memory-status")
    assert page.locator("tr.memory-row").count() == 3
    assert page.errors == []
