"""The browser tests' fixtures: one chromium per module, a page that records script errors,
and the servers most modules share. Playwright never downloads a browser here: it launches the
system's /usr/bin/chromium (the Makefile installs it when missing). Screenshots land in
tests/artifacts/ (git-ignored)."""

from __future__ import annotations

import os

import pytest
from browser_kit import CHROMIUM, CHROMIUM_ARGS

# `make test` installs chromium and sets ACTFLEX_REQUIRE_BROWSER=1, so there a missing browser
# fails the suite instead of skipping these tests; a bare `pytest` elsewhere skips them.
if os.environ.get("ACTFLEX_REQUIRE_BROWSER") == "1" and not CHROMIUM.exists():
    raise RuntimeError(f"ACTFLEX_REQUIRE_BROWSER=1 but {CHROMIUM} is missing")


def pytest_collection_modifyitems(config, items):
    """Skip this folder's tests without Debian's chromium (or without Playwright)."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing = "needs Playwright"
    else:
        missing = None if CHROMIUM.exists() else "needs Debian's chromium (make test installs it)"
    if missing:
        here = os.path.dirname(__file__)
        for item in items:
            if str(item.path).startswith(here):
                item.add_marker(pytest.mark.skip(reason=missing))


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
