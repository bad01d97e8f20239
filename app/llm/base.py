"""What a provider is asked and what it answers; the same for symbolic code and real models."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np


@dataclass
class ImageInput:
    """An image sent with a request: PNG bytes, their hash, and the pixels when at hand."""

    png: bytes
    sha256: str
    rgb: np.ndarray | None = None  # (H, W, 3) uint8, spares symbolic code a decode


@dataclass
class ModuleRequest:
    """One module call: the rendered prompt, images, the answer's JSON schema and inputs."""

    module: str
    prompt: str
    images: list[ImageInput]
    schema: dict[str, Any]
    # The module's structured inputs. Symbolic implementations compute from these; neural
    # providers see them only through the rendered prompt.
    context: dict[str, Any] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class ModuleResponse:
    """A provider's answer: raw text (JSON expected), token usage if known, and latency."""

    text: str
    latency_ms: float
    tokens_in: int | None = None
    tokens_out: int | None = None


class Provider(Protocol):
    """Something that answers module requests; `name` is the part before ':' in a model id."""

    name: str

    def execute(self, request: ModuleRequest, model: str) -> ModuleResponse: ...
