"""The knowledge library's store: documents, their chunks, and full-text search.

SQLite ranks with FTS5's BM25 over the `chunk_fts` table; PostgreSQL with `ts_rank_cd` over
`to_tsvector('english', ...)` of the chunk and its document's title (a GIN index on the chunk
text, revision 0001). Both stem English words, so "screws" finds "screw"."""

from __future__ import annotations

import re
import time
from dataclasses import dataclass

from sqlalchemy import func
from sqlalchemy import text as sql
from sqlmodel import select

from app.errors import NotFound
from app.store.engines import Database
from app.store.retry import make_restart_safe
from app.store.tables import KnowledgeChunk, KnowledgeDoc

CHUNK_CHARS = 600
_WORD = re.compile(r"[A-Za-z0-9]{3,}")


@dataclass
class ChunkHit:
    """One retrieved chunk and how well it matched (higher is better)."""

    chunk_id: int
    doc_id: int
    title: str
    text: str
    score: float


def split_chunks(text: str, limit: int = CHUNK_CHARS) -> list[str]:
    """Paragraphs (and Markdown sections) packed into chunks of at most about `limit` chars."""
    paragraphs = [p.strip() for p in re.split(r"\n\s*\n|\n(?=#)", text) if p.strip()]
    chunks: list[str] = []
    for para in paragraphs:
        if chunks and len(chunks[-1]) + len(para) + 2 <= limit and not para.startswith("#"):
            chunks[-1] += "\n\n" + para
        else:
            chunks.append(para)
    return chunks


def add_document(db: Database, *, title: str, text: str, tags: list[str],
                 format: str = "markdown") -> KnowledgeDoc:
    """Store a document and index its chunks."""
    with db.write() as s:
        doc = KnowledgeDoc(title=title, text=text, tags=tags, format=format,
                           created_at=time.time())
        s.add(doc)
        s.flush()
        for seq, chunk_text in enumerate(split_chunks(text)):
            chunk = KnowledgeChunk(doc_id=doc.id, seq=seq, text=chunk_text)
            s.add(chunk)
            s.flush()
            if db.is_postgres:
                continue  # the chunk table is its own index there
            s.execute(sql("INSERT INTO chunk_fts(rowid, text, title) VALUES (:id, :t, :title)"),
                      {"id": chunk.id, "t": chunk_text, "title": title})
    return doc


def list_documents(db: Database, limit: int = 100,
                   before: int | None = None) -> list[tuple[KnowledgeDoc, int]]:
    """Documents with their chunk counts, newest first, at most `limit`, older than row id
    `before` when given."""
    query = select(KnowledgeDoc)
    if before is not None:
        query = query.where(KnowledgeDoc.id < before)  # type: ignore[operator]
    with db.read() as s:
        docs = list(s.exec(query.order_by(KnowledgeDoc.id.desc()).limit(limit)))  # type: ignore[union-attr]
        counts = dict(s.exec(select(KnowledgeChunk.doc_id, func.count())
                             .where(KnowledgeChunk.doc_id.in_([d.id for d in docs]))  # type: ignore[union-attr]
                             .group_by(KnowledgeChunk.doc_id)).all())
    return [(d, counts.get(d.id, 0)) for d in docs]


def delete_document(db: Database, doc_id: int) -> None:
    """Remove a document, its chunks and their index entries; NotFound if absent."""
    with db.write() as s:
        doc = s.get(KnowledgeDoc, doc_id)
        if doc is None:
            raise NotFound(f"no knowledge document {doc_id}")
        for chunk in s.exec(select(KnowledgeChunk).where(KnowledgeChunk.doc_id == doc_id)):
            if not db.is_postgres:
                s.execute(sql("DELETE FROM chunk_fts WHERE rowid = :id"), {"id": chunk.id})
            s.delete(chunk)
        s.delete(doc)


def search(db: Database, query: str, limit: int = 5) -> list[ChunkHit]:
    """The chunks that best match any word of `query`, by BM25."""
    words = sorted({w.lower() for w in _WORD.findall(query)})
    if not words:
        return []
    if db.is_postgres:
        return _search_postgres(db, words, limit)
    match = " OR ".join(f'"{w}"' for w in words)  # quoted: user words never become FTS syntax
    with db.read() as s:
        rows = s.execute(sql(
            "SELECT c.id, c.doc_id, d.title, c.text, bm25(chunk_fts) AS rank "
            "FROM chunk_fts JOIN knowledgechunk c ON c.id = chunk_fts.rowid "
            "JOIN knowledgedoc d ON d.id = c.doc_id "
            "WHERE chunk_fts MATCH :q ORDER BY rank LIMIT :n"), {"q": match, "n": limit}).all()
    return [ChunkHit(chunk_id=r[0], doc_id=r[1], title=r[2], text=r[3], score=-r[4])
            for r in rows]


# The document's title counts as part of each of its chunks, weighted above the text.
_PG_VECTOR = ("setweight(to_tsvector('english', d.title), 'A') || "
              "to_tsvector('english', c.text)")


def _search_postgres(db: Database, words: list[str], limit: int) -> list[ChunkHit]:
    """Any of `words`, ranked by cover density; each word goes through plainto_tsquery, so
    none becomes query syntax (and a stop word matches nothing, as FTS5 would score it)."""
    params: dict[str, object] = {f"w{i}": w for i, w in enumerate(words)}
    query = " || ".join(f"plainto_tsquery('english', :w{i})" for i in range(len(words)))
    params["n"] = limit
    with db.read() as s:
        rows = s.execute(sql(
            f"SELECT c.id, c.doc_id, d.title, c.text, ts_rank_cd({_PG_VECTOR}, w.q) AS rank "
            f"FROM knowledgechunk c JOIN knowledgedoc d ON d.id = c.doc_id, "
            f"(SELECT {query} AS q) AS w WHERE {_PG_VECTOR} @@ w.q "
            "ORDER BY rank DESC, c.id LIMIT :n"), params).all()
    return [ChunkHit(chunk_id=r[0], doc_id=r[1], title=r[2], text=r[3], score=float(r[4]))
            for r in rows]


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
