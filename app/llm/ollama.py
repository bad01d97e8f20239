"""Ollama's native chat API: POST {base}/api/chat with base64 `images` on the message, the
answer's JSON schema in `format`, `stream: false`, and sampling in `options`."""

from __future__ import annotations

from typing import Any

from app.errors import BadInput
from app.llm import images as img
from app.llm.base import ModelOptions, ModuleRequest, ModuleResponse, ProviderContext
from app.llm.http import HttpPolicy, HttpProvider, bad_reply, reply_int, reply_str


class OllamaProvider(HttpProvider):
    """Answers module requests with a model served by Ollama (or anything speaking its API)."""

    name = "ollama"

    def base_url(self, options: ModelOptions) -> str:
        """Where this model is served."""
        return (options.base_url or self.settings.ollama_base_url).rstrip("/")

    def validate_model(self, model: str, options: ModelOptions) -> None:
        """A model id must name the model: `ollama:qwen2.5vl:7b`."""
        if not model or model == self.name:
            raise BadInput("Ollama model ids name the model, e.g. ollama:qwen2.5vl:7b")

    def execute(self, request: ModuleRequest, model: str) -> ModuleResponse:
        """One chat round trip; the assistant message's content is the answer."""
        options = request.options
        url = f"{self.base_url(options)}/api/chat"
        result = self.http.post(url, self.body(request, model), headers={},
                                policy=HttpPolicy.of(self.settings, options),
                                label=f"ollama:{model} at {self.base_url(options)}")
        data = result.data
        label = f"ollama:{model}"
        try:
            if data.get("error"):
                raise bad_reply(label, f"server error: {data['error']}", result)
            text = data["message"]["content"]
            if not isinstance(text, str):
                raise TypeError("content is not a string")
        except (AttributeError, KeyError, TypeError) as exc:
            raise bad_reply(label, f"unexpected reply ({exc!r})", result) from None
        return ModuleResponse(text=text, latency_ms=result.latency_ms,
                              tokens_in=reply_int(data.get("prompt_eval_count")),
                              tokens_out=reply_int(data.get("eval_count")),
                              finish_reason=reply_str(data.get("done_reason")),
                              response_model=reply_str(data.get("model")),
                              failed_attempts=result.failed_attempts)

    def body(self, request: ModuleRequest, model: str) -> dict[str, Any]:
        """The /api/chat request body."""
        options = request.options
        message: dict[str, Any] = {"role": "user", "content": request.prompt}
        if request.images:
            message["images"] = [img.b64(i) for i in request.images]
        body: dict[str, Any] = {"model": model, "messages": [message], "stream": False}
        if options.json_mode == "schema":
            body["format"] = request.schema
        elif options.json_mode == "json_object":
            body["format"] = "json"
        sampling = {"temperature": options.temperature, "seed": options.seed,
                    "num_predict": options.max_tokens}
        sampling = {k: v for k, v in sampling.items() if v is not None}
        if sampling:
            body["options"] = sampling
        body.update(options.extra_body)
        return body

    def probe(self, options: ModelOptions) -> list[str]:
        """The models the endpoint serves (GET /api/tags); ModelUnavailable if it is down."""
        data = self.http.get(f"{self.base_url(options)}/api/tags", headers={},
                             timeout_s=self.settings.model_probe_timeout_s)
        return sorted(str(m.get("name") or m.get("model")) for m in data.get("models", []))


def create(context: ProviderContext) -> OllamaProvider:
    """The `actflex.providers` entry point."""
    return OllamaProvider(context.settings, context.transport)
