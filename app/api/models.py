"""The model ids this server is configured for, and whether their endpoints answer."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from app.api.answers import ModelsPublic
from app.api.deps import RegistryDep, SettingsDep
from app.pipeline.loop import MODULES

router = APIRouter(tags=["models"])


@router.get("/models", response_model=ModelsPublic, response_model_exclude_unset=True)
def list_models(settings: SettingsDep, registry: RegistryDep) -> dict[str, Any]:
    """Defaults per module, configured model ids with their options, and each endpoint's
    reachability and served models (probed with ACTFLEX_MODEL_PROBE_TIMEOUT_S)."""
    defaults = {m: settings.default_models.get(m, settings.default_model) for m in MODULES}
    catalog = registry.catalog(["symbolic", *defaults.values()])
    return {"default_model": settings.default_model, "defaults": defaults, **catalog}
