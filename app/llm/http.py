"""The HTTP client model providers share: timeouts, a per-call deadline, retries and a size cap.

Policy (limits are settings):
- connect timeout and read timeout (the longest silence), both cut to what is left of the
  call's deadline, so a hung server fails the call at the deadline, not later;
- retries with exponential backoff and jitter on connection errors, timeouts, 408, 429 and 5xx;
  a Retry-After header is honoured, and if it points past the deadline the call gives up at
  once; other 4xx answers are the caller's mistake and are never retried;
- the body is read in chunks and cut off at the size cap (decoded bytes, so a compressed
  bomb counts at its real size);
- every failure ends as `ModelUnavailable`, carrying each attempt for the trace.
"""

from __future__ import annotations

import email.utils
import json
import random
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import httpx

from app.config import Settings
from app.errors import ModelUnavailable
from app.llm.base import BaseProvider, ModelOptions

RETRY_STATUSES = {408, 429}
BODY_IN_TRACE = 2000  # characters of an error body kept with the failed attempt


@dataclass(frozen=True)
class HttpPolicy:
    """Timeouts, retries and limits for one model call."""

    connect_timeout_s: float = 5.0
    read_timeout_s: float = 120.0
    deadline_s: float = 300.0
    retries: int = 3
    backoff_s: float = 0.5
    backoff_max_s: float = 10.0
    max_response_bytes: int = 2 * 1024 * 1024

    @classmethod
    def of(cls, settings: Settings, options: ModelOptions) -> HttpPolicy:
        """The server-wide policy with the model's own overrides."""
        return cls(connect_timeout_s=settings.model_connect_timeout_s,
                   read_timeout_s=options.read_timeout_s or settings.model_read_timeout_s,
                   deadline_s=options.deadline_s or settings.model_deadline_s,
                   retries=settings.model_http_retries, backoff_s=settings.model_backoff_s,
                   backoff_max_s=settings.model_backoff_max_s,
                   max_response_bytes=settings.model_max_response_bytes)


@dataclass
class HttpResult:
    """A parsed JSON reply, how long its attempt took, and the attempts that failed before."""

    data: Any
    latency_ms: float
    failed_attempts: list[dict[str, Any]] = field(default_factory=list)


class _Oversized(Exception):
    pass


class _DeadlinePassed(Exception):
    pass


def retry_after_seconds(value: str | None) -> float | None:
    """Seconds to wait from a Retry-After header (delta seconds or an HTTP date)."""
    if not value:
        return None
    value = value.strip()
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return max(0.0, when.timestamp() - time.time())


class JsonHttp:
    """Sends JSON requests under an `HttpPolicy`; one instance per provider (keeps connections)."""

    def __init__(self, transport: httpx.BaseTransport | None = None,
                 sleep: Callable[[float], None] = time.sleep,
                 jitter: Callable[[], float] = random.random):
        self._client = httpx.Client(transport=transport, follow_redirects=False)
        self._sleep, self._jitter = sleep, jitter

    def post(self, url: str, body: dict[str, Any], *, headers: dict[str, str],
             policy: HttpPolicy, label: str, deadline: float | None = None) -> HttpResult:
        """POST `body` and return the JSON reply, retrying as the policy allows."""
        started = time.monotonic()
        deadline = deadline or started + policy.deadline_s
        failures: list[dict[str, Any]] = []
        error = "the deadline passed before the first attempt"
        for attempt in range(policy.retries + 1):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            t0 = time.perf_counter()
            status: int | None = None
            content: bytes | None = None
            retry_after = None
            try:
                status, reply_headers, content = self._send(url, body, headers, policy,
                                                            remaining, deadline)
            except _Oversized as exc:
                failures.append(_attempt(str(exc), t0))
                raise ModelUnavailable(f"{label}: {exc}", attempts=failures) from None
            except httpx.ConnectTimeout:
                error = f"could not connect to {url} within {policy.connect_timeout_s:g} s"
            except (httpx.TimeoutException, _DeadlinePassed):
                out_of_time = deadline - time.monotonic() <= 0.05
                error = (f"no answer within the {policy.deadline_s:g} s deadline" if out_of_time
                         else f"no answer within {policy.read_timeout_s:g} s (read timeout)")
            except httpx.HTTPError as exc:  # refused, reset, protocol errors
                error = f"cannot reach {url}: {type(exc).__name__}: {exc}"
            else:
                if 200 <= status < 300:
                    return self._parsed(content, status, t0, failures, label)
                error = f"HTTP {status}: {_snippet(content, 300)}"
                if status not in RETRY_STATUSES and status < 500:
                    failures.append(_attempt(error, t0, status, content))
                    raise ModelUnavailable(f"{label}: {error}", attempts=failures)
                retry_after = retry_after_seconds(reply_headers.get("retry-after"))
            failures.append(_attempt(error, t0, status, content))
            if attempt == policy.retries:
                break
            wait = retry_after if retry_after is not None else self._backoff(policy, attempt)
            if time.monotonic() + wait >= deadline:
                if retry_after is not None:
                    error += f"; the server asked to retry after {wait:g} s, past the deadline"
                break
            self._sleep(wait)
        elapsed = time.monotonic() - started
        raise ModelUnavailable(f"{label}: gave up after {len(failures)} attempt(s) in "
                               f"{elapsed:.1f} s; last error: {error}", attempts=failures)

    @staticmethod
    def _parsed(content: bytes, status: int, t0: float, failures: list[dict[str, Any]],
                label: str) -> HttpResult:
        """The JSON of a 2xx reply; a reply that is not JSON is a broken server, not retried."""
        try:
            data = json.loads(content)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            failures.append(_attempt(f"reply is not JSON: {exc}", t0, status, content))
            raise ModelUnavailable(f"{label}: HTTP {status} reply is not JSON",
                                   attempts=failures) from None
        return HttpResult(data=data, latency_ms=(time.perf_counter() - t0) * 1000,
                          failed_attempts=failures)

    def get(self, url: str, *, headers: dict[str, str], timeout_s: float,
            max_bytes: int = 1024 * 1024) -> Any:
        """One GET with a short timeout and no retries (for probing an endpoint)."""
        policy = HttpPolicy(connect_timeout_s=timeout_s, read_timeout_s=timeout_s,
                            deadline_s=timeout_s, max_response_bytes=max_bytes)
        try:
            status, _, content = self._send(url, None, headers, policy, timeout_s,
                                            time.monotonic() + timeout_s)
        except (httpx.HTTPError, _DeadlinePassed, _Oversized) as exc:
            raise ModelUnavailable(f"{url}: {type(exc).__name__}: {exc}") from None
        if not 200 <= status < 300:
            raise ModelUnavailable(f"{url}: HTTP {status}: {_snippet(content, 200)}")
        try:
            return json.loads(content)
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise ModelUnavailable(f"{url}: reply is not JSON") from None

    def _send(self, url: str, body: dict[str, Any] | None, headers: dict[str, str],
              policy: HttpPolicy, remaining: float,
              deadline: float) -> tuple[int, httpx.Headers, bytes]:
        """One request; the body is streamed so the size cap and deadline hold mid-reply."""
        read = min(policy.read_timeout_s, remaining)
        timeout = httpx.Timeout(connect=min(policy.connect_timeout_s, remaining), read=read,
                                write=read, pool=min(policy.connect_timeout_s, remaining))
        method = "GET" if body is None else "POST"
        with self._client.stream(method, url, json=body, headers=headers,
                                 timeout=timeout) as response:
            declared = response.headers.get("content-length", "")
            if declared.isdigit() and int(declared) > policy.max_response_bytes:
                raise _Oversized(f"reply of {declared} bytes exceeds the "
                                 f"{policy.max_response_bytes}-byte limit")
            chunks, size = [], 0
            for chunk in response.iter_bytes():
                size += len(chunk)
                if size > policy.max_response_bytes:
                    raise _Oversized(f"reply exceeds the {policy.max_response_bytes}-byte "
                                     "limit")
                if time.monotonic() > deadline:  # a server trickling bytes forever
                    raise _DeadlinePassed()
                chunks.append(chunk)
            return response.status_code, response.headers, b"".join(chunks)

    def _backoff(self, policy: HttpPolicy, attempt: int) -> float:
        # "Equal jitter": at least half the exponential step, so retries from many workers
        # spread out without ever retrying at once.
        step = min(policy.backoff_max_s, policy.backoff_s * 2 ** attempt)
        return step / 2 + self._jitter() * step / 2

    def close(self) -> None:
        """Close pooled connections."""
        self._client.close()


class HttpProvider(BaseProvider):
    """A provider that answers over HTTP: the settings it was made with and one JsonHttp
    (its transport replaceable, for tests)."""

    abilities = frozenset({"validate", "probe"})

    def __init__(self, settings: Settings, transport: httpx.BaseTransport | None = None):
        self.settings = settings
        self.http = JsonHttp(transport)


def bad_reply(label: str, problem: str, result: HttpResult) -> ModelUnavailable:
    """The error for a 2xx reply whose JSON is not the protocol's shape; the reply is kept."""
    body = json.dumps(result.data)[:BODY_IN_TRACE]
    attempt = {"error": problem, "status": 200, "latency_ms": result.latency_ms, "body": body}
    return ModelUnavailable(f"{label}: {problem}", attempts=[*result.failed_attempts, attempt])


def _attempt(error: str, t0: float, status: int | None = None,
             body: bytes | None = None) -> dict[str, Any]:
    """One failed attempt as the trace stores it."""
    return {"error": error, "status": status, "latency_ms": (time.perf_counter() - t0) * 1000,
            "body": _snippet(body, BODY_IN_TRACE) if body else None}


def _snippet(content: bytes | None, limit: int) -> str:
    text = (content or b"").decode("utf-8", errors="replace").strip()
    return text if len(text) <= limit else text[:limit] + "…"


def reply_int(value: Any) -> int | None:
    """A count from a server's reply (a token count), or None when it sent none or no int."""
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def reply_str(value: Any) -> str | None:
    """A name from a server's reply (a finish reason, a model), or None when empty."""
    return value if isinstance(value, str) and value else None
