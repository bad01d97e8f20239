"""Error answers in one shape (schemas.ErrorBody): the app's own errors, FastAPI's request
validation, Starlette's HTTP errors and anything unexpected."""

from __future__ import annotations

import json
from collections.abc import Mapping
from http import HTTPStatus
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException as StarletteHTTPException

from app import errors
from app.api.schemas import ERROR_DESCRIPTIONS, ErrorBody
from app.errors import ActFlexError
from app.store.db import DISK_FULL, LOCKED, sqlite_says

MAX_LISTED = 10  # field problems spelled out in `detail`; `errors` has them all

# The HTTP status of each error family member; the nearest class in an error's MRO decides,
# and anything unlisted (a stage failing inside a request) is a 500.
STATUS: dict[type[ActFlexError], int] = {
    errors.BadInput: 422, errors.NotFound: 404, errors.Conflict: 409, errors.TooLarge: 413,
    errors.UnsupportedMedia: 415, errors.Unauthorized: 401, errors.Forbidden: 403,
    errors.QueueFull: 429, errors.Busy: 503, errors.InvalidModelOutput: 422,
    errors.DecodeFailed: 422, errors.ModelUnavailable: 502,
}


def http_status(exc: ActFlexError) -> int:
    """The status the API answers `exc` with."""
    return next((STATUS[k] for k in type(exc).__mro__ if k in STATUS), 500)


def http_headers(exc: ActFlexError) -> dict[str, str]:
    """Headers the answer to `exc` carries besides the ErrorBody."""
    if isinstance(exc, errors.Unauthorized):
        return {"WWW-Authenticate": "Bearer"}
    if isinstance(exc, errors.Overloaded):
        return {"Retry-After": str(exc.retry_after_s)}
    return {}


def error_response(status: int, detail: str, reason: str, *, errors: list | None = None,
                   headers: Mapping[str, str] | None = None) -> JSONResponse:
    """An ErrorBody as a JSON response."""
    body: dict[str, Any] = {"detail": detail, "reason": reason}
    if errors is not None:
        body["errors"] = errors
    return JSONResponse(body, status_code=status, headers=dict(headers or {}))


def field_errors(exc: RequestValidationError) -> list[dict[str, Any]]:
    """FastAPI's validation errors without their `input` and `ctx` (which echo the request)."""
    return [{"loc": [p if isinstance(p, int) else str(p) for p in e.get("loc", ())],
             "msg": str(e.get("msg", "")), "type": str(e.get("type", ""))}
            for e in exc.errors()]


def validation_detail(errors: list[dict[str, Any]]) -> str:
    """'query.limit: Input should be ...; title: ...' as the monitor shows it ('body' left out)."""
    parts = [f"{'.'.join(str(p) for p in e['loc'] if p != 'body') or 'request'}: {e['msg']}"
             for e in errors[:MAX_LISTED]]
    if len(errors) > MAX_LISTED:
        parts.append(f"and {len(errors) - MAX_LISTED} more")
    return "; ".join(parts) or "invalid request"


def add_error_handlers(app: FastAPI) -> None:
    """Answer every error with an ErrorBody; an ActFlexError with its class's status (STATUS).

    Some errors come from the framework, not a route: FastAPI's validation 422 (documented as
    HTTPValidationError, answered as an ErrorBody now), the 400 for a body that cannot be
    parsed and the 413 of the body-size limit. The schema says so for every route.
    """
    _document_framework_errors(app)

    @app.exception_handler(ActFlexError)
    async def _actflex_error(_request: Request, exc: ActFlexError) -> JSONResponse:
        return error_response(http_status(exc), str(exc), exc.reason, headers=http_headers(exc))

    @app.exception_handler(RequestValidationError)
    async def _invalid_request(_request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = field_errors(exc)
        return error_response(422, validation_detail(errors), "invalid_request", errors=errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_request: Request, exc: StarletteHTTPException) -> Response:
        if exc.status_code in (204, 304) or exc.status_code < 200:
            return Response(status_code=exc.status_code, headers=exc.headers)
        detail = exc.detail if isinstance(exc.detail, str) else json.dumps(exc.detail)
        try:
            reason = HTTPStatus(exc.status_code).name.lower()  # "not_found", "bad_request"
        except ValueError:
            reason = "error"
        return error_response(exc.status_code, detail, reason, headers=exc.headers)

    @app.exception_handler(Exception)
    async def _unexpected(_request: Request, exc: Exception) -> JSONResponse:
        store = store_trouble(exc)
        if store is not None:
            return store
        # The server still logs the traceback; the caller learns nothing of the internals.
        return error_response(500, "internal server error", "internal_error")


def store_trouble(exc: BaseException) -> JSONResponse | None:
    """A full disk (507) or a store locked past every retry (503), said as such; None for
    anything else."""
    orig = getattr(exc, "orig", exc)
    if sqlite_says(exc, *DISK_FULL) or type(orig).__name__ == "DiskFull":
        return error_response(507, "the store's disk is full: nothing was saved; free space "
                              "and try again", "insufficient_storage")
    if sqlite_says(exc, *LOCKED):
        return error_response(503, "the store is locked by another process: nothing was "
                              "saved; try again shortly", "store_busy",
                              headers={"Retry-After": "5"})
    return None


REF = "#/components/schemas/"


def _document_framework_errors(app: FastAPI) -> None:
    """Make app.openapi() name ErrorBody wherever FastAPI put HTTPValidationError, and list
    400 and 413 on every operation that takes a body."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = generate()
        for operations in schema.get("paths", {}).values():
            for operation in operations.values():
                answer = operation.get("responses", {}).get("422")
                media = (answer or {}).get("content", {}).get("application/json", {})
                if media.get("schema", {}).get("$ref") == REF + "HTTPValidationError":
                    media["schema"] = {"$ref": REF + "ErrorBody"}
                    answer["description"] = ERROR_DESCRIPTIONS[422]
                if "requestBody" in operation:
                    for code in ("400", "413"):
                        operation["responses"].setdefault(code, {
                            "description": ERROR_DESCRIPTIONS[int(code)],
                            "content": {"application/json": {
                                "schema": {"$ref": REF + "ErrorBody"}}}})
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        for name in ("HTTPValidationError", "ValidationError"):
            components.pop(name, None)
        if "ErrorBody" not in components:
            body = ErrorBody.model_json_schema(ref_template=REF + "{model}")
            components.update(body.pop("$defs", {}))
            components["ErrorBody"] = body
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]
