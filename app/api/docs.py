"""The interactive API docs (/docs, /redoc) with their scripts served by this app, not a CDN.

FastAPI's own docs pages load Swagger UI and ReDoc from a CDN, which leaves them blank on a
machine without internet. The assets come from the pinned `fastapi-offline` package (its
`static/` folder holds the Swagger UI bundle and ReDoc's standalone build); the pages are
FastAPI's, built with `get_swagger_ui_html` / `get_redoc_html` pointing at those files.
"""

from __future__ import annotations

from pathlib import Path

import fastapi_offline
from fastapi import FastAPI
from fastapi.openapi.docs import (
    get_redoc_html,
    get_swagger_ui_html,
    get_swagger_ui_oauth2_redirect_html,
)
from fastapi.responses import HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

ASSETS = Path(fastapi_offline.__file__).resolve().parent / "static"
PREFIX = "/docs-assets"
# ReDoc's menu always shows a "by Redocly" logo loaded from its CDN; its bundle is served with
# that one address swapped for an empty local image, so the page makes no outside request.
REDOC_LOGO = "https://cdn.redoc.ly/redoc/logo-mini.svg"
EMPTY_SVG = "data:image/svg+xml,%3Csvg xmlns='http://www.w3.org/2000/svg'/%3E"


def add_docs(app: FastAPI) -> None:
    """Serve /docs and /redoc from local assets; the app must be built with docs_url=None."""
    redoc_js = (ASSETS / "redoc.standalone.js").read_text(encoding="utf-8").replace(
        REDOC_LOGO, EMPTY_SVG)

    @app.get(f"{PREFIX}/redoc.standalone.js", include_in_schema=False)
    def redoc_bundle() -> Response:  # registered before the mount, so it wins
        return Response(redoc_js, media_type="text/javascript",
                        headers={"Cache-Control": "public, max-age=3600"})

    app.mount(PREFIX, StaticFiles(directory=ASSETS), name="docs-assets")
    title = f"{app.title} API"

    @app.get("/docs", include_in_schema=False)
    def swagger_ui() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json", title=title,
            oauth2_redirect_url="/docs/oauth2-redirect",
            swagger_js_url=f"{PREFIX}/swagger-ui-bundle.js",
            swagger_css_url=f"{PREFIX}/swagger-ui.css",
            swagger_favicon_url=f"{PREFIX}/favicon.png")

    @app.get("/docs/oauth2-redirect", include_in_schema=False)
    def swagger_redirect() -> HTMLResponse:
        return get_swagger_ui_oauth2_redirect_html()

    @app.get("/redoc", include_in_schema=False)
    def redoc() -> HTMLResponse:
        # No Google Fonts either: ReDoc falls back to the browser's own fonts.
        return get_redoc_html(openapi_url=app.openapi_url or "/openapi.json", title=title,
                              redoc_js_url=f"{PREFIX}/redoc.standalone.js",
                              redoc_favicon_url=f"{PREFIX}/favicon.png",
                              with_google_fonts=False)
