"""The browser page at `/` and the API docs at `/docs`, both without a CDN: the page's
assets are in service/web/, Swagger UI's come from the swagger-ui-bundle package."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse

WEB = Path(__file__).resolve().parents[1] / "web"

router = APIRouter(include_in_schema=False)


@router.get("/")
def index() -> FileResponse:
    return FileResponse(WEB / "index.html", media_type="text/html")


@router.get("/docs/openapi.json")
def docs_schema(request: Request) -> JSONResponse:
    """The schema for the bundled Swagger UI (4.15), which refuses the `openapi: 3.1.0`
    FastAPI writes although it renders this schema; /openapi.json itself stays 3.1."""
    return JSONResponse({**request.app.openapi(), "openapi": "3.0.3"})


@router.get("/docs")
def docs(request: Request) -> HTMLResponse:
    return get_swagger_ui_html(openapi_url="/docs/openapi.json", title="pgt-study API",
                               swagger_js_url="/static/swagger/swagger-ui-bundle.js",
                               swagger_css_url="/static/swagger/swagger-ui.css",
                               swagger_favicon_url="/static/swagger/favicon-32x32.png")
