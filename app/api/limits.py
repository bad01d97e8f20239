"""Request limits: a middleware that refuses bodies over the upload limit with 413, and strict
UTF-8 in form fields; and the middleware that gives each request its id for the logs.

Starlette reads any body size by default. This checks Content-Length up front and also counts
the bytes of chunked bodies as they stream, so an oversized upload is cut off before it is
parsed or stored.
"""

from __future__ import annotations

import json
import re
import uuid

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app import logs


class BodyTooLarge(Exception):
    """Raised inside `receive` once the body passes the limit."""


class HttpMiddleware:
    """An ASGI wrapper that sees HTTP requests (`http`); websockets and lifespan pass by."""

    def __init__(self, app: ASGIApp):
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            await self.http(scope, receive, send)
        else:
            await self.app(scope, receive, send)

    async def http(self, scope: Scope, receive: Receive, send: Send) -> None:
        await self.app(scope, receive, send)


class BodySizeLimit(HttpMiddleware):
    """Wraps an ASGI app; bodies larger than `max_bytes` get 413."""

    def __init__(self, app: ASGIApp, max_bytes: int):
        super().__init__(app)
        self.max_bytes = max_bytes

    async def http(self, scope: Scope, receive: Receive, send: Send) -> None:
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.max_bytes:
            await self._reject(send)
            return
        seen = 0
        too_large = False
        rejected = False

        async def counting_receive() -> Message:
            nonlocal seen, too_large
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    too_large = True
                    raise BodyTooLarge()
            return message

        async def guarded_send(message: Message) -> None:
            # Frameworks may turn the exception into their own error (FastAPI answers 400 for
            # any failure while parsing a form); once the body was too large, answer 413.
            nonlocal rejected
            if not too_large:
                await send(message)
            elif not rejected:
                rejected = True
                await self._reject(send)

        try:
            await self.app(scope, counting_receive, guarded_send)
        except BodyTooLarge:
            if not rejected:
                await self._reject(send)

    async def _reject(self, send: Send) -> None:
        body = json.dumps({"detail": f"request body exceeds {self.max_bytes} bytes",
                           "reason": "too_large"}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})


def refuse_invalid_utf8() -> None:
    """Form fields must be valid UTF-8 (or the charset the form declares): Starlette reads
    undecodable bytes as latin-1, which turns a wrong byte into a silently different task.
    Raising here makes the form unparseable, which FastAPI answers with a 400."""
    from starlette import formparsers

    def strict(src: bytes | bytearray, codec: str) -> str:
        return bytes(src).decode(codec)

    formparsers._user_safe_decode = strict  # type: ignore[attr-defined]


_REQUEST_ID = re.compile(r"[A-Za-z0-9._-]{1,64}")


class RequestIds(HttpMiddleware):
    """Each request's id: the caller's X-Request-ID when it is a plain token, else a new one;
    set for the log lines of the request (app/logs.py) and sent back as X-Request-ID."""

    async def http(self, scope: Scope, receive: Receive, send: Send) -> None:
        given = dict(scope.get("headers") or []).get(b"x-request-id", b"").decode("latin-1")
        request_id = given if _REQUEST_ID.fullmatch(given) else uuid.uuid4().hex[:16]
        token = logs.REQUEST.set(request_id)

        async def send_with_id(message: Message) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []),
                                                  (b"x-request-id", request_id.encode())]}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            logs.REQUEST.reset(token)
