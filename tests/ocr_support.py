"""The `require_ocr` fixture: tests that read text in drawings need Debian's tesseract-ocr.

`make test` installs it and sets ACTFLEX_REQUIRE_OCR=1, so there a missing engine fails these
tests; a bare `pytest` on a machine without tesseract skips them."""

from __future__ import annotations

import os

import pytest

from app.llm.symbolic.drawing import ocr


@pytest.fixture
def require_ocr() -> None:
    """Skip (or, under ACTFLEX_REQUIRE_OCR=1, fail) when tesseract is not installed."""
    if ocr.available():
        return
    if os.environ.get("ACTFLEX_REQUIRE_OCR") == "1":
        pytest.fail("ACTFLEX_REQUIRE_OCR=1 but the tesseract program is missing "
                    "(apt-get install tesseract-ocr, or run make test)")
    pytest.skip("tesseract is not installed")
