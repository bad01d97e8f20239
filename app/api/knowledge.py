"""The knowledge library: add, list, delete and search documents."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Response
from pydantic import BaseModel, Field

from app.api.deps import MAX_ROW_ID, DbDep, RowId
from app.api.schemas import error_responses
from app.store import knowledge as kb

router = APIRouter(prefix="/knowledge", tags=["knowledge"])


class DocumentIn(BaseModel):
    title: str = Field(min_length=1, max_length=200)
    text: str = Field(min_length=1, max_length=1_000_000)
    tags: list[str] = Field(default_factory=list, max_length=50)
    format: Literal["markdown", "text"] = "markdown"


class DocumentOut(BaseModel):
    id: int
    title: str
    tags: list[str]
    format: str
    chunks: int
    created_at: float


@router.post("", status_code=201, response_model=DocumentOut,
             responses=error_responses(422))
def add_document(doc: DocumentIn, db: DbDep) -> DocumentOut:
    """Add a Markdown or plain-text document; it is chunked and indexed for retrieval."""
    stored = kb.add_document(db, title=doc.title.strip(), text=doc.text, tags=doc.tags,
                             format=doc.format)
    return DocumentOut(id=stored.id, title=stored.title, tags=stored.tags or [],
                       format=stored.format, chunks=len(kb.split_chunks(doc.text)),
                       created_at=stored.created_at)


@router.get("", response_model=list[DocumentOut], responses=error_responses(422))
def list_documents(db: DbDep, response: Response, limit: int = Query(100, ge=1, le=1000),
                   before: int | None = Query(None, ge=1, le=MAX_ROW_ID,
                                              description="X-Next-Cursor of the page before")
                   ) -> list[DocumentOut]:
    """The documents, newest first, at most `limit` a page; a full page names the next in
    `X-Next-Cursor` (pass it as `?before=`)."""
    rows = kb.list_documents(db, limit, before)
    if len(rows) == limit:
        response.headers["X-Next-Cursor"] = str(rows[-1][0].id)
    return [DocumentOut(id=d.id, title=d.title, tags=d.tags or [], format=d.format, chunks=n,
                        created_at=d.created_at) for d, n in rows]


@router.get("/search", responses=error_responses(422))
def search(db: DbDep, q: str = Query(..., min_length=1, max_length=500),
           limit: int = Query(5, ge=1, le=50)) -> list[dict]:
    """The best-matching chunks (BM25; higher score is better)."""
    return [hit.__dict__ for hit in kb.search(db, q, limit)]


@router.delete("/{doc_id}", status_code=204, response_class=Response,
               responses=error_responses(404, 422))
def delete_document(doc_id: RowId, db: DbDep) -> Response:
    """Remove a document and its index entries."""
    kb.delete_document(db, doc_id)
    return Response(status_code=204)
