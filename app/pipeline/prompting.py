"""Prompt templates: one Markdown file per module with a `version` in its front matter."""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path
from string import Template

from app.llm.recorder import Prompt

PROMPT_DIR = Path(__file__).parent / "prompts"
_FRONT = re.compile(r"\A---\n(.*?)\n---\n", re.DOTALL)


@lru_cache
def load_template(module: str) -> tuple[str, Template]:
    """The template's version and body for `module`."""
    text = (PROMPT_DIR / f"{module}.md").read_text()
    front = _FRONT.match(text)
    if not front:
        raise ValueError(f"prompt {module}.md has no front matter")
    version = re.search(r"^version:\s*(\S+)", front.group(1), re.MULTILINE)
    if not version:
        raise ValueError(f"prompt {module}.md has no version")
    return version.group(1), Template(text[front.end():])


def render(module: str, **values: object) -> Prompt:
    """Fill the module's template; every placeholder must be given."""
    version, template = load_template(module)
    return Prompt(template=f"{module}.md", version=version,
                  text=template.substitute({k: str(v) for k, v in values.items()}))
