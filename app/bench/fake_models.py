"""Fake model servers for tests and benchmarks: real HTTP servers on 127.0.0.1 speaking the
Ollama (/api/chat) or OpenAI (/v1/chat/completions) wire format.

They answer like a model would, from the request alone (app/bench/fake_answers.py: the module,
inputs and pixels are read from the request, the symbolic solvers compute the answer, `Faults`
makes it as imperfect as a small vision model's). A `script` of faults (status codes,
Retry-After, hangs, oversized or given answers) is played first, one item per chat request.
Requests that lack what the protocol needs (images for vision modules, a schema) are refused
with 400 and listed in `problems`.
"""

from __future__ import annotations

import base64
import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from app.bench.fake_answers import (
    VISION,
    Faults,
    answer_text,
    garble,
    infer_module,
    perturb_keypoint,
    solve,
)

__all__ = ["FakeModelServer", "Faults", "garble", "infer_module", "perturb_keypoint", "solve"]


class _QuietServer(ThreadingHTTPServer):
    daemon_threads = True
    block_on_close = False

    def handle_error(self, request: Any, client_address: Any) -> None:
        pass  # clients that hang up mid-reply (size cap, deadline) are part of the tests


class FakeModelServer:
    """One fake model endpoint; `url` is what ACTFLEX_*_BASE_URL should be set to."""

    def __init__(self, protocol: str, *, coords: str = "pixels", style: str | None = None,
                 api_key: str | None = None, served: tuple[str, ...] = (),
                 hang: bool = False, refuse_schema: bool = False, faults: Faults | None = None,
                 port: int = 0, reports_model: str | None = None, cached_tokens: int = 0):
        assert protocol in ("ollama", "openai")
        self.protocol, self.coords, self.style, self.api_key = protocol, coords, style, api_key
        self.served, self.hang, self.refuse_schema = served, hang, refuse_schema
        self.faults = faults
        # What the replies say beyond the answer: the model that ran (None: the one asked
        # for) and how many prompt tokens came from a cache (OpenAI's usage details only).
        self.reports_model, self.cached_tokens = reports_model, cached_tokens
        self.script: list[dict[str, Any]] = []
        self.requests: list[dict[str, Any]] = []
        self.problems: list[str] = []
        self._release = threading.Event()
        self._lock = threading.Lock()
        self._httpd = _QuietServer(("127.0.0.1", port), self._handler())
        self._thread = threading.Thread(target=self._httpd.serve_forever, args=(0.05,),
                                        daemon=True)

    @property
    def url(self) -> str:
        port = self._httpd.server_address[1]
        return f"http://127.0.0.1:{port}" + ("/v1" if self.protocol == "openai" else "")

    def start(self) -> FakeModelServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._release.set()  # free hung handlers
        self._httpd.shutdown()
        self._httpd.server_close()

    def chat_requests(self) -> list[dict[str, Any]]:
        """The chat requests received so far."""
        with self._lock:
            return [r for r in self.requests if r["path"].endswith(("/api/chat",
                                                                     "/chat/completions"))]

    # ---- request handling -------------------------------------------------------------

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *_args: Any) -> None:
                pass

            def do_GET(self) -> None:  # noqa: N802 (http.server's naming)
                server._record(self, None)
                if server.hang:
                    server._release.wait(60)
                    return
                if self.path == "/api/tags":
                    self._json(200, {"models": [{"name": m} for m in server.served]})
                elif self.path == "/v1/models":
                    self._json(200, {"object": "list", "data": [
                        {"id": m, "object": "model"} for m in server.served]})
                else:
                    self._json(404, {"error": "not found"})

            def do_POST(self) -> None:  # noqa: N802
                length = int(self.headers.get("content-length") or 0)
                body = json.loads(self.rfile.read(length) or b"{}")
                server._record(self, body)
                status, payload, headers = server._chat(self.path, dict(self.headers), body)
                if status == -1:  # hang: accept, then never answer
                    server._release.wait(60)
                    return
                self._json(status, payload, headers)

            def _json(self, status: int, payload: Any,
                      headers: dict[str, str] | None = None) -> None:
                data = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                for key, value in (headers or {}).items():
                    self.send_header(key, value)
                self.end_headers()
                self.wfile.write(data)

        return Handler

    def _record(self, handler: BaseHTTPRequestHandler, body: Any) -> None:
        with self._lock:
            self.requests.append({"path": handler.path, "headers": dict(handler.headers),
                                  "body": body, "at": time.monotonic()})

    def _chat(self, path: str, headers: dict[str, str],
              body: dict[str, Any]) -> tuple[int, Any, dict[str, str]]:
        """(status, payload, headers) for one chat request; status -1 means hang."""
        expected = "/api/chat" if self.protocol == "ollama" else "/v1/chat/completions"
        if path != expected:
            return 404, {"error": f"no route {path}"}, {}
        if self.hang:
            return -1, None, {}
        if self.api_key and headers.get("Authorization") != f"Bearer {self.api_key}":
            return 401, {"error": {"message": "invalid API key"}}, {}
        with self._lock:
            step = self.script.pop(0) if self.script else None
        if step and "status" in step:
            extra = {"Retry-After": str(step["retry_after"])} if "retry_after" in step else {}
            return step["status"], {"error": step.get("error", "scripted failure")}, extra
        if step and step.get("hang"):
            return -1, None, {}
        fmt = body.get("response_format") or {}
        if self.refuse_schema and fmt.get("type") == "json_schema":
            return 400, {"error": {"message": "response_format json_schema is not supported"}}, {}
        if step and "oversize" in step:
            return 200, self._reply(body, "x" * step["oversize"]), {}
        try:
            prompt, images, schema = self._unpack(body)
        except ValueError as exc:
            self.problems.append(str(exc))
            return 400, {"error": str(exc)}, {}
        if step and "text" in step:
            return 200, self._reply(body, step["text"]), {}
        module = infer_module(schema, prompt)
        if module in VISION and not images:
            self.problems.append(f"{module} request without an image")
            return 400, {"error": f"{module} needs an image"}, {}
        try:
            answer = self._answer(module, prompt, images)
        except Exception as exc:  # a confused model still answers something
            answer = f"Sorry, I could not do that ({type(exc).__name__}: {exc})."
        return 200, self._reply(body, answer), {}

    def _answer(self, module: str, prompt: str, images: list[bytes]) -> str:
        """The answer's text: a good model's, made as imperfect as `faults` says."""
        return answer_text(module, prompt, images, self.coords, self.style, self.faults)

    def _unpack(self, body: dict[str, Any]) -> tuple[str, list[bytes], dict | None]:
        """Prompt, decoded images and schema from a request in this server's protocol."""
        [message] = body["messages"]
        if self.protocol == "ollama":
            if body.get("stream") is not False:
                raise ValueError("stream must be false")
            images = [base64.b64decode(i) for i in message.get("images", [])]
            schema = body.get("format") if isinstance(body.get("format"), dict) else None
            if "format" not in body:
                raise ValueError("no format (JSON schema) in the request")
            return message["content"], images, schema
        content = message["content"]
        parts = content if isinstance(content, list) else [{"type": "text", "text": content}]
        prompt = "".join(p["text"] for p in parts if p["type"] == "text")
        images = []
        for part in parts:
            if part["type"] == "image_url":
                url = part["image_url"]["url"]
                head, _, data = url.partition(",")
                if not head.startswith("data:image/") or not head.endswith(";base64"):
                    raise ValueError(f"image_url is not a base64 data URL: {head[:40]}")
                images.append(base64.b64decode(data))
        fmt = body.get("response_format")
        if fmt is None:
            raise ValueError("no response_format in the request")
        if fmt.get("type") == "json_schema":
            return prompt, images, fmt["json_schema"]["schema"]
        return prompt, images, None

    def _reply(self, body: dict[str, Any], text: str) -> dict[str, Any]:
        """The wire-format reply carrying `text` as the assistant's answer; an answer longer
        than the request's max_tokens (four characters a token) is cut there, as a model's
        is, and its finish reason is "length"."""
        tokens_in, tokens_out = len(json.dumps(body)) // 4, max(1, len(text) // 4)
        limit = (body.get("options") or {}).get("num_predict") if self.protocol == "ollama" \
            else body.get("max_tokens")
        finish = "stop"
        if limit is not None and tokens_out > limit:
            text, tokens_out, finish = text[:limit * 4], limit, "length"
        model = self.reports_model or body.get("model")
        if self.protocol == "ollama":
            return {"model": model, "created_at": "2025-01-01T00:00:00Z",
                    "message": {"role": "assistant", "content": text}, "done": True,
                    "done_reason": finish, "prompt_eval_count": tokens_in,
                    "eval_count": tokens_out}
        return {"id": "chatcmpl-fake", "object": "chat.completion", "created": int(time.time()),
                "model": model,
                "choices": [{"index": 0, "finish_reason": finish,
                             "message": {"role": "assistant", "content": text}}],
                "usage": {"prompt_tokens": tokens_in, "completion_tokens": tokens_out,
                          "total_tokens": tokens_in + tokens_out,
                          "prompt_tokens_details": {"cached_tokens": min(self.cached_tokens,
                                                                         tokens_in)}}}
