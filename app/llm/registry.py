"""Resolves model ids of the form "provider:model" (or a bare provider name) to a provider, and
holds each model's options (ACTFLEX_MODEL_OPTIONS)."""

from __future__ import annotations

import logging
import time
from concurrent.futures import ThreadPoolExecutor
from importlib.metadata import EntryPoint, entry_points
from typing import Any

import httpx
from pydantic import ValidationError

from app.config import Settings
from app.errors import ActFlexError, BadInput
from app.llm.base import ABILITIES, ModelOptions, ModelPrice, Provider, ProviderContext
from app.llm.symbolic.provider import SymbolicProvider

log = logging.getLogger(__name__)


class Registry:
    """The providers this process knows, by name, and the options of configured models.

    A provider's declared abilities (app.llm.base.Provider) say whether the registry asks it
    to validate ids ("validate") and to describe its endpoint ("probe", for GET /api/models).
    """

    def __init__(self, providers: list[Provider] | None = None,
                 options: dict[str, dict[str, Any]] | None = None,
                 prices: dict[str, dict[str, Any]] | None = None):
        self._providers: dict[str, Provider] = {}
        for provider in providers if providers is not None else [SymbolicProvider()]:
            self.register(provider)
        self._options: dict[str, ModelOptions] = {}
        for key, raw in (options or {}).items():
            name = key.partition(":")[0]
            if name not in self._providers:
                raise ValueError(f"model options for {key!r}: unknown provider {name!r}")
            merged = {**(options or {}).get(name, {}), **raw} if key != name else raw
            try:
                self._options[key] = ModelOptions.model_validate(merged)
            except ValidationError as exc:
                raise ValueError(f"model options for {key!r} are invalid: {exc}") from exc
        self._prices: dict[str, ModelPrice] = {}
        for key, raw in (prices or {}).items():
            try:
                self._prices[key] = ModelPrice.model_validate(raw)
            except ValidationError as exc:
                raise ValueError(f"the price of {key!r} is invalid: {exc}") from exc

    def register(self, provider: Provider) -> None:
        """Add or replace a provider (tests register fakes this way)."""
        self._providers[provider.name] = provider

    def names(self) -> list[str]:
        """Known provider names."""
        return sorted(self._providers)

    def configured_ids(self) -> list[str]:
        """Model ids named in the options (provider-wide entries excluded)."""
        return sorted(k for k in self._options if ":" in k)

    def options(self, model_id: str) -> ModelOptions:
        """The model's options: its own entry, else its provider's, else the defaults."""
        name = model_id.partition(":")[0]
        return self._options.get(model_id) or self._options.get(name) or ModelOptions()

    def price(self, model_id: str) -> ModelPrice | None:
        """The model's price (ACTFLEX_MODEL_PRICES): its own entry, else its provider's, else
        None (the call's cost stays unknown)."""
        return self._prices.get(model_id) or self._prices.get(model_id.partition(":")[0])

    def resolve(self, model_id: str) -> tuple[Provider, str]:
        """The provider and model name for `model_id`; BadInput if it cannot be served."""
        name, _, model = model_id.partition(":")
        provider = self._providers.get(name)
        if provider is None:
            raise BadInput(f"unknown model provider {name!r} in {model_id!r}; "
                           f"known: {', '.join(self.names())}")
        if "validate" in provider.abilities:
            provider.validate_model(model, self.options(model_id))
        return provider, model or name

    def catalog(self, model_ids: list[str]) -> dict[str, Any]:
        """The given and configured ids with their options, and whether each endpoint answers
        (probed in parallel, so a dead endpoint costs one probe timeout, not one per model)."""
        ids = sorted(set(model_ids) | set(self.configured_ids()))
        probes: dict[tuple[str, str | None], tuple[Provider, ModelOptions]] = {}
        entries = []
        for model_id in ids:
            name = model_id.partition(":")[0]
            provider, options = self._providers.get(name), self.options(model_id)
            remote = provider is not None and "probe" in provider.abilities
            url = provider.base_url(options) if remote else None
            entry: dict[str, Any] = {"id": model_id, "provider": name, "endpoint": url,
                                     "options": options.model_dump(exclude_defaults=True)}
            try:
                self.resolve(model_id)
            except BadInput as exc:
                entry["error"] = str(exc)
            if remote and url:
                probes.setdefault((name, url), (provider, options))
            entries.append(entry)
        for name, provider in self._providers.items():  # each endpoint, even if no id uses it
            url = provider.base_url(ModelOptions()) if "probe" in provider.abilities else None
            if url:
                probes.setdefault((name, url), (provider, ModelOptions()))
        with ThreadPoolExecutor(max_workers=max(1, min(8, len(probes)))) as pool:
            results = dict(zip(probes, pool.map(lambda p: _probe(*p), probes.values()),
                               strict=True))
        endpoints = [{"provider": name, "url": url, **result}
                     for (name, url), result in results.items()]
        for entry in entries:
            result = results.get((entry["provider"], entry["endpoint"]))
            if entry.get("error"):
                entry["reachable"] = False
            elif result is None:  # in-process providers (symbolic, replay) are always there
                entry["reachable"] = True
            else:
                model = entry["id"].partition(":")[2]
                entry["reachable"] = result["reachable"]
                entry["served"] = model in result["models"] if result["reachable"] else None
        return {"models": entries, "endpoints": endpoints}


def _probe(provider: Any, options: ModelOptions) -> dict[str, Any]:
    """Whether the endpoint answers, what it serves, and how fast."""
    start = time.perf_counter()
    try:
        models = provider.probe(options)
    except ActFlexError as exc:
        return {"reachable": False, "models": [], "error": str(exc),
                "latency_ms": round((time.perf_counter() - start) * 1000, 1)}
    return {"reachable": True, "models": models, "error": None,
            "latency_ms": round((time.perf_counter() - start) * 1000, 1)}


PROVIDER_GROUP = "actflex.providers"  # entry points: name = "module:factory"
# The built-in providers, as pyproject.toml registers them; used where the package's metadata
# lacks the group (run from a source tree that was never installed).
BUILT_IN = {"symbolic": "app.llm.symbolic.provider:create", "ollama": "app.llm.ollama:create",
            "openai": "app.llm.openai_compat:create", "replay": "app.llm.replay:create"}


def provider_factories() -> dict[str, EntryPoint]:
    """Every registered provider factory by entry-point name; an installed package may add
    providers or replace a built-in one by registering its name."""
    found = {ep.name: ep for ep in entry_points(group=PROVIDER_GROUP)}
    for name, value in BUILT_IN.items():
        found.setdefault(name, EntryPoint(name, value, PROVIDER_GROUP))
    return found


def build_registry(settings: Settings, *, recorded: Any = None,
                   transport: httpx.BaseTransport | None = None) -> Registry:
    """Every provider the entry points offer; `replay` only when `recorded` (a job id -> trace
    rows lookup, see app.llm.replay) is given, since the store lives above this layer. A
    plugin that fails to load is left out with a warning, not a service that cannot start."""
    context = ProviderContext(settings=settings, transport=transport, recorded=recorded)
    providers: list[Any] = []
    for name, entry in provider_factories().items():
        try:
            provider = entry.load()(context)
        except Exception as exc:  # noqa: BLE001 - any failure of a third party's code
            log.warning("model provider %r (%s) failed to load: %s", name, entry.value, exc)
            continue
        if provider is None:
            continue
        unknown = set(provider.abilities) - ABILITIES
        if unknown:
            log.warning("model provider %r declares unknown abilities %s; they are ignored",
                        name, sorted(unknown))
        providers.append(provider)
    return Registry(providers, options=settings.model_options, prices=settings.model_prices)
