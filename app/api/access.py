"""Access to the API: API keys and roles on every route, Host and Origin checks, the
monitor's session cookie, and the answers for refused and throttled requests.

A request carries its key as `Authorization: Bearer <key>` or, from the browser monitor, in
the `actflex_key` cookie set by `POST /api/session` (EventSource, <img> and the 3D view's
websocket cannot send headers). Until the first key is made the service is open, and then it
answers only on loopback (app.trust.check_bind at start, `open_beyond_loopback` on every
request). Once a key was made it stays closed, even after the last one is revoked, until
`actflex keys open` (fail closed).
"""

from __future__ import annotations

import asyncio
import copy
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Annotated, Any

from fastapi import APIRouter, Depends, FastAPI, Request, Response
from fastapi.responses import JSONResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel, Field
from starlette.types import ASGIApp, Receive, Scope, Send

from app.api.deps import DbDep, SettingsDep
from app.api.limits import HttpMiddleware
from app.api.schemas import ErrorBody
from app.config import Settings
from app.errors import Forbidden, Unauthorized
from app.store import keys
from app.store.control import Actor
from app.store.db import Database
from app.store.tables import ApiKey
from app.trust import KEY_COOKIE, SAFE_METHODS, host_allowed, is_loopback, may, origin_allowed

REFUSALS: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorBody, "description": "no key, or an unknown or revoked one"},
    403: {"model": ErrorBody, "description": "the key's role may not do this, or a foreign "
                                            "Host or Origin"},
}
THROTTLED: dict[int | str, dict[str, Any]] = {
    429: {"model": ErrorBody, "description": "the queue or this key's share of it is full; "
                                           "see Retry-After"},
}

bearer = HTTPBearer(auto_error=False, description="an API key from `actflex keys create`")
BearerDep = Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]


def presented_key(request: Request, credentials: HTTPAuthorizationCredentials | None) -> str:
    """The key a request carries: the bearer token, else the monitor's cookie, else ''."""
    if credentials is not None:
        return credentials.credentials
    return request.cookies.get(KEY_COOKIE, "")


def caller(db: Database, key: str) -> ApiKey | None:
    """The key's row; None while the service is open (no live keys). Unauthorized if the
    service has keys and this is not one of them."""
    if key:
        row = keys.find_key(db, key)
        if row is not None:
            return row
    if not keys.closed(db):
        return None
    raise Unauthorized("this service needs an API key: send 'Authorization: Bearer <key>'"
                       if not key else "unknown or revoked API key")


# Key lookups run on threads of their own, not on the pool that routes and event streams
# share: a safety stop's check never queues behind hundreds of stream reads.
_LOOKUPS = ThreadPoolExecutor(8, thread_name_prefix="key-lookup")


def open_beyond_loopback(settings: Settings) -> Forbidden:
    """The refusal of an open service bound beyond this machine (the last key was reopened
    while it ran): checked on every request, not only at start-up."""
    return Forbidden(f"this service listens on {settings.host} and has no API key: it answers "
                     "no one until a key exists (actflex keys create NAME --role admin)")


def require(write_role: str) -> Callable[..., Any]:
    """A dependency: reads need any key, other methods need `write_role` (operator/admin)."""

    async def check(request: Request, db: DbDep, settings: SettingsDep,
                    credentials: BearerDep) -> ApiKey | None:
        key = presented_key(request, credentials)
        row = await asyncio.get_running_loop().run_in_executor(_LOOKUPS, caller, db, key)
        if row is None and not is_loopback(settings.host):
            raise open_beyond_loopback(settings)
        needed = "read" if request.method in SAFE_METHODS else write_role
        if row is not None and not may(row.role, needed):
            raise Forbidden(f"key {row.name!r} is {row.role}; this needs {needed}")
        request.state.key = row
        return row

    return check


def submitter(request: Request) -> str | None:
    """The name of the key that made this request (None when the service is open)."""
    row = getattr(request.state, "key", None)
    return row.name if row is not None else None


def actor(request: Request) -> Actor | None:
    """Who made this request, for the rules on steering someone else's job (None: open)."""
    row = getattr(request.state, "key", None)
    return Actor(row.name, may(row.role, "admin")) if row is not None else None


class HostOriginCheck(HttpMiddleware):
    """Refuse requests whose Host names another site (DNS rebinding) and state-changing
    requests from pages of other origins (cross-site forms and fetches)."""

    def __init__(self, app: ASGIApp, settings: Settings):
        super().__init__(app)
        self.settings = settings

    async def http(self, scope: Scope, receive: Receive, send: Send) -> None:
        headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host")
        local = (scope.get("server") or (None,))[0]
        problem = None
        if not host_allowed(host, self.settings, local):
            problem = (f"Host {host!r} is not this service; add it to ACTFLEX_ALLOWED_HOSTS "
                       "if it is")
        elif scope["method"] not in SAFE_METHODS and (
                not origin_allowed(headers.get("origin"), host, self.settings)
                or headers.get("sec-fetch-site") == "cross-site"):
            problem = (f"cross-origin request from {headers.get('origin')!r} refused; add the "
                       "origin to ACTFLEX_ALLOWED_ORIGINS if it is yours")
        if problem is None:
            await self.app(scope, receive, send)
            return
        response = JSONResponse({"detail": problem, "reason": "forbidden"}, status_code=403)
        await response(scope, receive, send)


class SessionLogin(BaseModel):
    key: str = Field(min_length=1, max_length=200)


class SessionPublic(BaseModel):
    mode: str  # "open" (no keys configured) or "keys"
    name: str | None = None
    role: str | None = None


session_router = APIRouter(prefix="/session", tags=["session"], responses=REFUSALS)


@session_router.get("", response_model=SessionPublic)
def who_am_i(request: Request, db: DbDep, credentials: BearerDep) -> SessionPublic:
    """Whether the service needs a key, and whose key this request carries."""
    if not keys.closed(db):
        return SessionPublic(mode="open")
    row = caller(db, presented_key(request, credentials))
    assert row is not None
    return SessionPublic(mode="keys", name=row.name, role=row.role)


@session_router.post("", response_model=SessionPublic)
def log_in(body: SessionLogin, response: Response, db: DbDep) -> SessionPublic:
    """Check a key and keep it in an HttpOnly session cookie (the browser monitor's login)."""
    row = keys.find_key(db, body.key)
    if row is None:
        raise Unauthorized("unknown or revoked API key")
    # No Max-Age: the cookie lasts as long as the browser session. Strict: never sent with
    # a request another site starts.
    response.set_cookie(KEY_COOKIE, body.key, httponly=True, samesite="strict", path="/")
    return SessionPublic(mode="keys", name=row.name, role=row.role)


@session_router.delete("", response_model=SessionPublic)
def log_out(response: Response, db: DbDep) -> SessionPublic:
    """Forget the session cookie."""
    response.delete_cookie(KEY_COOKIE, path="/")
    return SessionPublic(mode="keys" if keys.closed(db) else "open")


KEY_OPTIONAL = ("/api/health", "/api/session")  # answer without a key, say more with one


def _document_security(app: FastAPI) -> None:
    """Make /openapi.json say what a request needs now: no key while the service is open, a
    bearer key once it is closed (optional on health and the session routes)."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        schema = copy.deepcopy(generate())
        db = getattr(app.state, "db", None)
        is_open = db is not None and not keys.closed(db)
        for path, operations in schema.get("paths", {}).items():
            for operation in operations.values():
                if "security" not in operation:
                    continue
                if is_open:
                    del operation["security"]
                elif path in KEY_OPTIONAL:
                    operation["security"] = [{}, *operation["security"]]
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def install(app: FastAPI, settings: Settings) -> None:
    """Add the session routes, the Host/Origin check and the documented security."""
    app.include_router(session_router, prefix="/api")
    app.add_middleware(HostOriginCheck, settings=settings)
    _document_security(app)
