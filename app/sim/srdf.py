"""A robot package's SRDF, read for one thing: the link pairs its authors say never need a
self-collision check (`<disable_collisions link1=... link2=...>`, which MoveIt's setup
assistant writes for pairs that are adjacent, always touching or never touching over its
sampled postures). The self-collision check skips them (template field `allowed_contacts`)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from app.errors import BadInput


def disabled_pairs(data: bytes, links: set[str] | None = None) -> list[tuple[str, str]]:
    """The SRDF's disabled link pairs, each sorted, in file order, without repeats; only pairs
    of `links` when given. BadInput when it is not an SRDF."""
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise BadInput(f"the SRDF is not XML: {exc}") from exc
    if root.tag != "robot":
        raise BadInput(f"the SRDF's root element is <{root.tag}>, not <robot>")
    out: list[tuple[str, str]] = []
    seen = set()
    for item in root.iter("disable_collisions"):
        a, b = item.get("link1"), item.get("link2")
        if not a or not b or a == b:
            continue
        pair = (a, b) if a < b else (b, a)
        if pair in seen or (links is not None and not set(pair) <= links):
            continue
        seen.add(pair)
        out.append(pair)
    return out
