"""The documentation: the mkdocs site builds with --strict, offline, and the README stays short
with every relative link pointing at a file of the repository.

mkdocs and mkdocs-material are in the dev extra, so nothing here is skipped: a missing mkdocs
is a failure.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote, urlsplit

import yaml

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
MAX_README_LINES = 250

# A Markdown link or image: [text](target) or ![alt](target), target up to a space or ")".
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
# Assets a page would fetch from another host: scripts, stylesheets, images, fonts.
EXTERNAL_ASSET = re.compile(
    r"<(?:script|img|iframe|source)\b[^>]*\bsrc=\"(?:https?:)?//"
    r"|<link\b[^>]*\bhref=\"(?:https?:)?//[^\"]*\"[^>]*>"
    r"|@import\s+url\(\s*['\"]?(?:https?:)?//",
    re.IGNORECASE,
)


def nav_pages(nav: list) -> list[str]:
    """Every page file named in mkdocs.yml's nav, in order."""
    pages: list[str] = []
    for entry in nav:
        value = next(iter(entry.values())) if isinstance(entry, dict) else entry
        if isinstance(value, list):
            pages.extend(nav_pages(value))
        else:
            pages.append(value)
    return pages


def page_html(site: Path, page: str) -> Path:
    """Where mkdocs (directory URLs) writes a page: index.md -> index.html, x.md -> x/index.html."""
    stem = page.removesuffix(".md")
    return site / "index.html" if stem == "index" else site / stem / "index.html"


def offline_env() -> dict[str, str]:
    """The environment with every proxy pointing at a closed port, so a fetch would fail."""
    env = {k: v for k, v in os.environ.items() if "proxy" not in k.lower()}
    dead = "http://127.0.0.1:9"
    env.update(HTTP_PROXY=dead, HTTPS_PROXY=dead, ALL_PROXY=dead, http_proxy=dead,
               https_proxy=dead, all_proxy=dead, NO_PROXY="", no_proxy="",
               NO_MKDOCS_2_WARNING="1")
    return env


def test_mkdocs_builds_strict_and_offline(tmp_path: Path) -> None:
    site = tmp_path / "site"
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT, env=offline_env(), capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert (site / "index.html").is_file()
    assert (site / "img" / "monitor.png").is_file()

    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    pages = nav_pages(config["nav"])
    assert {"index.md", "monitor.md", "api.md", "settings.md", "ARCHITECTURE.md",
            "RESULTS.md", "benchmarks.md", "deployment.md"} <= set(pages)
    for page in pages:
        assert (ROOT / "docs" / page).is_file(), page
        html = page_html(site, page)
        assert html.is_file(), f"{page} was not built ({html})"
        fetched = EXTERNAL_ASSET.findall(html.read_text())
        assert not fetched, f"{page} loads assets from another host: {fetched}"


def readme_links() -> list[str]:
    return LINK.findall(README.read_text())


def test_readme_is_short() -> None:
    lines = README.read_text().splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines"


def test_readme_relative_links_exist() -> None:
    links = readme_links()
    relative = [t for t in links if not urlsplit(t).scheme and not t.startswith(("#", "//"))]
    assert relative, "README.md should link to the docs pages"
    missing = []
    for target in relative:
        path = unquote(urlsplit(target).path)
        if path and not (README.parent / path).exists():
            missing.append(target)
    assert not missing, f"README.md links to files that do not exist: {missing}"


def test_every_setting_is_documented():
    from app.config import Settings

    text = (ROOT / "docs" / "settings.md").read_text()
    assert [f for f in Settings.model_fields if f"`ACTFLEX_{f.upper()}`" not in text] == []


def test_a_dotenv_file_sets_settings_and_the_environment_wins(tmp_path, monkeypatch):
    from app.config import Settings

    (tmp_path / ".env").write_text("ACTFLEX_PORT=9123\nACTFLEX_OCR=cli\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("ACTFLEX_PORT", raising=False)
    monkeypatch.setenv("ACTFLEX_OCR", "0")
    settings = Settings()
    assert (settings.port, settings.ocr) == (9123, "0")
