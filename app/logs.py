"""Log lines with the job, step, worker and request they are about, as text or one JSON object
per line (ACTFLEX_LOG_FORMAT=json), at ACTFLEX_LOG_LEVEL; uvicorn's access log goes the same way.

Who a line is about is kept in context variables: a worker sets its id once and the job and
step as it runs them, the API's middleware sets the request id (X-Request-ID, or a new one).
Threads started for a job copy nothing by themselves, so a line from such a thread carries
only what its own code sets.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from contextvars import ContextVar
from typing import Any

JOB: ContextVar[str | None] = ContextVar("actflex_job", default=None)
STEP: ContextVar[int | None] = ContextVar("actflex_step", default=None)
WORKER: ContextVar[str | None] = ContextVar("actflex_worker", default=None)
REQUEST: ContextVar[str | None] = ContextVar("actflex_request", default=None)
CONTEXT = {"job_id": JOB, "step": STEP, "worker": WORKER, "request_id": REQUEST}
# Attributes every LogRecord has: anything else on a record came from `extra=` and is logged.
_PLAIN = set(vars(logging.makeLogRecord({}))) | {"message", "asctime", "color_message"}


def about() -> dict[str, Any]:
    """The job, step, worker and request the current line is about, where known."""
    return {key: var.get() for key, var in CONTEXT.items() if var.get() is not None}


class JsonLines(logging.Formatter):
    """One JSON object per record: time, level, logger, message, context, extra fields."""

    def format(self, record: logging.LogRecord) -> str:
        line: dict[str, Any] = {
            "ts": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created))
            + f".{int(record.msecs):03d}Z",
            "level": record.levelname.lower(), "logger": record.name,
            "message": record.getMessage(), **about()}
        if record.name == "uvicorn.access" and isinstance(record.args, tuple) \
                and len(record.args) == 5:
            client, method, path, version, status = record.args
            line.update(client=client, method=method, path=path, http_version=version,
                        status=status)
        line.update({k: v for k, v in vars(record).items() if k not in _PLAIN})
        if record.exc_info:
            line["exception"] = self.formatException(record.exc_info)
        return json.dumps(line, default=str)


class ContextText(logging.Formatter):
    """The usual text line, with what the record is about in brackets."""

    def __init__(self) -> None:
        super().__init__("%(asctime)s %(levelname)s %(name)s %(message)s")

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        context = " ".join(f"{k}={v}" for k, v in about().items())
        return f"{text} [{context}]" if context else text


def setup(log_format: str = "text", level: str = "INFO") -> None:
    """Route every logger (uvicorn's included) to stderr in one format, at one level."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(JsonLines() if log_format == "json" else ContextText())
    root = logging.getLogger()
    for old in list(root.handlers):
        root.removeHandler(old)
    root.addHandler(handler)
    root.setLevel(level.upper())
    for name in ("uvicorn", "uvicorn.error", "uvicorn.access"):
        logger = logging.getLogger(name)
        logger.handlers.clear()
        logger.propagate = True
