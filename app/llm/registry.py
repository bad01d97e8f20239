"""Resolves model ids of the form "provider:model" (or a bare provider name) to a provider."""

from __future__ import annotations

from app.errors import BadInput
from app.llm.base import Provider
from app.llm.symbolic.provider import SymbolicProvider


class Registry:
    """The providers this process knows, by name."""

    def __init__(self, providers: list[Provider] | None = None):
        self._providers: dict[str, Provider] = {}
        for provider in providers if providers is not None else [SymbolicProvider()]:
            self.register(provider)

    def register(self, provider: Provider) -> None:
        """Add or replace a provider (tests register fakes this way)."""
        self._providers[provider.name] = provider

    def names(self) -> list[str]:
        """Known provider names."""
        return sorted(self._providers)

    def resolve(self, model_id: str) -> tuple[Provider, str]:
        """The provider and model name for `model_id`; BadInput if the provider is unknown."""
        name, _, model = model_id.partition(":")
        provider = self._providers.get(name)
        if provider is None:
            raise BadInput(f"unknown model provider {name!r} in {model_id!r}; "
                           f"known: {', '.join(self.names())}")
        return provider, model or name
