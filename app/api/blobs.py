"""Stored images by content hash."""

from __future__ import annotations

from fastapi import APIRouter, Response

from app.api.deps import DbDep
from app.api.schemas import error_responses
from app.store import queries as q

router = APIRouter(prefix="/blobs", tags=["blobs"])


@router.get("/{sha256}", response_class=Response, responses={
    200: {"description": "the image", "content": {"image/png": {}, "image/jpeg": {}}},
    **error_responses(404, 422)})
def get_blob(sha256: str, db: DbDep) -> Response:
    """The image with this SHA-256 (uploads and camera frames); immutable, so cacheable."""
    blob = q.get_blob(db, sha256)
    return Response(blob.data, media_type=blob.media_type,
                    headers={"Cache-Control": "public, max-age=31536000, immutable"})
