"""OpenAI-compatible chat completions (vLLM, LM Studio, llama.cpp server, cloud APIs):
POST {base}/chat/completions with images as `image_url` data URLs and the answer's JSON schema
in `response_format`.

Servers differ in what `response_format` they accept. `json_mode` chooses per model; when a
server refuses the schema with a 400 that names it, the provider falls back to `json_object`,
then to plain text (the schema is in the prompt anyway), and remembers that for the process.
"""

from __future__ import annotations

import os
import re
import time
from typing import Any

import httpx

from app.config import Settings
from app.errors import BadInput, ModelUnavailable
from app.llm import images as img
from app.llm.base import (
    JsonMode,
    ModelOptions,
    ModuleRequest,
    ModuleResponse,
    ProviderContext,
)
from app.llm.http import (
    HttpPolicy,
    HttpProvider,
    HttpResult,
    bad_reply,
    reply_int,
    reply_str,
)

FALLBACK: dict[JsonMode, JsonMode] = {"schema": "json_object", "json_object": "text"}
_REFUSED_FORMAT = re.compile(r"response_format|json_schema|json_object|structured", re.I)


class OpenAICompatProvider(HttpProvider):
    """Answers module requests with a model behind an OpenAI-compatible endpoint."""

    name = "openai"

    def __init__(self, settings: Settings, transport: httpx.BaseTransport | None = None):
        super().__init__(settings, transport)
        self._mode: dict[tuple[str, str], JsonMode] = {}  # learnt fallbacks per endpoint+model

    def base_url(self, options: ModelOptions) -> str | None:
        """Where this model is served, if configured."""
        base = options.base_url or self.settings.openai_base_url
        return base.rstrip("/") if base else None

    def validate_model(self, model: str, options: ModelOptions) -> None:
        """A model id names the model, and an endpoint must be configured for it."""
        if not model or model == self.name:
            raise BadInput("OpenAI-compatible model ids name the model, "
                           "e.g. openai:qwen2.5-vl-32b-instruct")
        if not self.base_url(options):
            raise BadInput(f"no endpoint for openai:{model}: set ACTFLEX_OPENAI_BASE_URL or a "
                           "base_url in ACTFLEX_MODEL_OPTIONS")

    def headers(self, options: ModelOptions) -> dict[str, str]:
        """The Authorization header, with the key read from the environment or settings."""
        key = None
        if options.api_key_env:
            key = os.environ.get(options.api_key_env)
        elif self.settings.openai_api_key:
            key = self.settings.openai_api_key.get_secret_value()
        return {"Authorization": f"Bearer {key}"} if key else {}

    def execute(self, request: ModuleRequest, model: str) -> ModuleResponse:
        """One chat completion, falling back to a simpler JSON mode if the server refuses one."""
        options = request.options
        base = self.base_url(options)
        if base is None:
            raise ModelUnavailable(f"no endpoint configured for openai:{model}")
        policy = HttpPolicy.of(self.settings, options)
        deadline = time.monotonic() + policy.deadline_s
        key = (base, model)
        mode = self._mode.get(key, options.json_mode)
        earlier: list[dict[str, Any]] = []
        while True:
            try:
                result = self.http.post(f"{base}/chat/completions",
                                        self.body(request, model, mode),
                                        headers=self.headers(options), policy=policy,
                                        label=f"openai:{model} at {base}", deadline=deadline)
                break
            except ModelUnavailable as exc:
                last = exc.attempts[-1] if exc.attempts else {}
                refused = (last.get("status") in (400, 422) and mode in FALLBACK
                           and _REFUSED_FORMAT.search(last.get("body") or ""))
                if not refused:
                    exc.attempts = earlier + exc.attempts
                    raise
                earlier += exc.attempts
                mode = self._mode[key] = FALLBACK[mode]
        result.failed_attempts = earlier + result.failed_attempts
        text, usage = _answer(result, f"openai:{model}")
        choice = result.data["choices"][0]
        details = usage.get("prompt_tokens_details")
        return ModuleResponse(text=text, latency_ms=result.latency_ms,
                              tokens_in=reply_int(usage.get("prompt_tokens")),
                              tokens_out=reply_int(usage.get("completion_tokens")),
                              finish_reason=reply_str(choice.get("finish_reason")),
                              response_model=reply_str(result.data.get("model")),
                              tokens_cached=reply_int(details.get("cached_tokens"))
                              if isinstance(details, dict) else None,
                              failed_attempts=result.failed_attempts)

    def body(self, request: ModuleRequest, model: str, mode: JsonMode) -> dict[str, Any]:
        """The /chat/completions request body."""
        options = request.options
        content: str | list[dict[str, Any]] = request.prompt
        if request.images:  # text-only models may reject the list form, so only when needed
            content = [{"type": "text", "text": request.prompt}] + [
                {"type": "image_url", "image_url": {"url": img.data_url(i)}}
                for i in request.images]
        body: dict[str, Any] = {"model": model, "stream": False,
                                "messages": [{"role": "user", "content": content}]}
        if mode == "schema":
            body["response_format"] = {"type": "json_schema", "json_schema": {
                "name": request.module, "schema": request.schema}}
        elif mode == "json_object":
            body["response_format"] = {"type": "json_object"}
        for field, value in (("temperature", options.temperature), ("seed", options.seed),
                             ("max_tokens", options.max_tokens)):
            if value is not None:
                body[field] = value
        body.update(options.extra_body)
        return body

    def probe(self, options: ModelOptions) -> list[str]:
        """The models the endpoint serves (GET /models); ModelUnavailable if it is down."""
        base = self.base_url(options)
        if base is None:
            raise ModelUnavailable("no endpoint configured (ACTFLEX_OPENAI_BASE_URL)")
        data = self.http.get(f"{base}/models", headers=self.headers(options),
                             timeout_s=self.settings.model_probe_timeout_s)
        return sorted(str(m.get("id")) for m in data.get("data", []) if isinstance(m, dict))


def _answer(result: HttpResult, label: str) -> tuple[str, dict]:
    """The first choice's text and the usage block; ModelUnavailable on any other shape."""
    data = result.data
    try:
        message = data["choices"][0]["message"]
        content = message.get("content")
        if isinstance(content, list):  # some servers answer in parts
            content = "".join(p.get("text", "") for p in content if isinstance(p, dict))
        if content is None:  # a refusal or a tool call: no text to validate, so re-ask
            content = str(message.get("refusal") or "")
        usage = data.get("usage") or {}
        if not isinstance(content, str) or not isinstance(usage, dict):
            raise TypeError("content or usage has the wrong type")
    except (AttributeError, IndexError, KeyError, TypeError) as exc:
        raise bad_reply(label, f"unexpected reply ({exc!r})", result) from None
    return content, usage


def create(context: ProviderContext) -> OpenAICompatProvider:
    """The `actflex.providers` entry point."""
    return OpenAICompatProvider(context.settings, context.transport)
