"""Cursor pages of a list: where the next page starts, as an opaque token a client hands back.

A cursor is the last row's sort key (created_at, id), so a page is the same whatever was
added since the first one: new jobs sort before it, not into it.
"""

from __future__ import annotations

import base64
import binascii
import math
from urllib.parse import urlencode

from app.errors import BadInput
from app.store.jobs import JobFilter


def make_cursor(created_at: float, row_id: str) -> str:
    """The token for the page after the row (created_at, id)."""
    return base64.urlsafe_b64encode(f"{created_at!r}|{row_id}".encode()).decode().rstrip("=")


def read_cursor(cursor: str | None) -> tuple[float, str] | None:
    """The (created_at, id) a token names; BadInput for one this server did not make."""
    if not cursor:
        return None
    try:
        text = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)).decode()
        when, row_id = text.split("|", 1)
        key = (float(when), row_id)
    except (binascii.Error, UnicodeDecodeError, ValueError):
        raise BadInput(f"cursor {cursor[:40]!r} is not one this server gave") from None
    if not math.isfinite(key[0]) or not row_id:
        raise BadInput(f"cursor {cursor[:40]!r} is not one this server gave")
    return key


def query_with(only: JobFilter, limit: int, cursor: str) -> str:
    """The query string of the next page: the same filters and limit, the new cursor."""
    params = {k: v for k, v in vars(only).items() if v is not None}
    return urlencode({**params, "limit": limit, "cursor": cursor})
