"""The product-family vocabulary (vocabulary.yaml beside this file): which words a task uses for a
family, and what that family calls a part in each role."""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import yaml

VOCABULARY = Path(__file__).with_name("vocabulary.yaml")
GENERIC = {"device", "devices", "unit", "units", "module", "modules", "electronic",
           "electronics"}  # product words that say nothing of the kind of product
ROLES = ("cover", "plate", "box", "metal", "slender", "base", "many")


@dataclass(frozen=True)
class Family:
    """One product family: its name and its word per role."""

    name: str
    roles: dict[str, str]
    own: frozenset[str] = frozenset()  # the roles the family's own entry names
    stack: tuple[str, ...] = ()  # its parts top first, base left out ("cell+": in copies)

    def has(self, role: str) -> bool:
        """Whether the family names this role itself (rather than falling back)."""
        return role in self.own

    def word(self, role: str) -> str:
        """The family's name for a role (`metal` falls back to `box`)."""
        if role == "metal" and "metal" not in self.roles:
            role = "box"
        return self.roles[role]

    def copies_word(self) -> str | None:
        """What the family calls a part drawn as several alike copies, if it says."""
        return self.roles.get("many") if "many" in self.own else None


@lru_cache(maxsize=1)
def _load() -> tuple[Family, list[tuple[Family, re.Pattern]], frozenset[str]]:
    """The default family, the families with their task patterns, and every part word."""
    data = yaml.safe_load(VOCABULARY.read_text())
    default_roles = data["default"]["roles"]
    default = Family("default", dict(default_roles))
    families, words = [], set(default_roles.values())
    for name, spec in data["families"].items():
        roles = {**default_roles, **spec.get("roles", {})}
        unknown = set(roles) - set(ROLES)
        if unknown:
            raise ValueError(f"{VOCABULARY.name}: family {name} has unknown roles {unknown}")
        alternatives = "|".join(re.escape(w).replace(r"\ ", r"\s+") for w in spec["words"])
        own = frozenset(spec.get("roles", {}))
        stack = tuple(spec.get("stack", ()))
        pattern = re.compile(rf"\b(?:{alternatives})s?\b", re.I)
        families.append((Family(name, roles, own, stack), pattern))
        words |= set(roles.values()) | set(spec.get("parts", []))
        words |= {w.rstrip("+") for w in stack}
    return default, families, frozenset(w.lower() for w in words)


def family_for(*texts: str) -> Family:
    """The family of the first text that names one (task first, then the drawing's own text);
    within a text, the family of the word that comes last."""
    default, families, _ = _load()
    for text in texts:
        # The product's own noun comes last in its phrase (a toy car is a vehicle, a laptop
        # battery a battery), unless it is a word for anything ("keypad device").
        found = [(m.group(0).lower() not in GENERIC, m.end(), -k, family)
                 for k, (family, pattern) in enumerate(families)
                 for m in ([*pattern.finditer(text)][-1:] if text else [])]
        if found:
            return max(found, key=lambda f: f[:3])[3]
    return default


def part_words() -> frozenset[str]:
    """Every word the vocabulary knows as a part name."""
    return _load()[2]
