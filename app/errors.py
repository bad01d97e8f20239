"""The one exception hierarchy: modules raise these, the worker turns them into failed steps with
their `reason`, and the API answers them with their `http_status` (app/api/problems.py)."""

from __future__ import annotations


class ActFlexError(Exception):
    """Base class; `reason` is the short machine-readable code stored on a step or job, and
    `http_status` the status the API answers with when a request raises it."""

    reason = "error"
    http_status = 500

    def __init__(self, message: str = "", *, reason: str | None = None):
        super().__init__(message or self.reason)
        if reason:
            self.reason = reason

    def http_headers(self) -> dict[str, str]:
        """Headers the API's answer carries besides the ErrorBody (none by default)."""
        return {}


class BadInput(ActFlexError):
    """A request the user can fix (422)."""

    reason = "bad_input"
    http_status = 422


class NotFound(ActFlexError):
    """An unknown id or name (404)."""

    reason = "not_found"
    http_status = 404


class Conflict(ActFlexError):
    """The resource is in the wrong state for this request (409)."""

    reason = "conflict"
    http_status = 409


class TooLarge(ActFlexError):
    """An upload over the size or pixel limits (413)."""

    reason = "too_large"
    http_status = 413


class UnsupportedMedia(ActFlexError):
    """An upload that is not a PNG or JPEG by content (415)."""

    reason = "unsupported_media_type"
    http_status = 415


class Unauthorized(ActFlexError):
    """No key, or a key that is unknown or revoked, while the service has keys (401)."""

    reason = "unauthorized"
    http_status = 401

    def http_headers(self) -> dict[str, str]:
        return {"WWW-Authenticate": "Bearer"}


class Forbidden(ActFlexError):
    """A key whose role may not do this, or a request from a foreign origin or host (403)."""

    reason = "forbidden"
    http_status = 403


class QueueFull(ActFlexError):
    """Admission control: the queue, or this key's share of it, is full (429)."""

    reason = "queue_full"
    http_status = 429

    def __init__(self, message: str, *, retry_after_s: int):
        super().__init__(message)
        self.retry_after_s = retry_after_s

    def http_headers(self) -> dict[str, str]:
        return {"Retry-After": str(self.retry_after_s)}


class Busy(ActFlexError):
    """The server holds as much of something as it will (event streams, decodes): 503."""

    reason = "busy"
    http_status = 503

    def __init__(self, message: str, *, retry_after_s: int = 5):
        super().__init__(message)
        self.retry_after_s = retry_after_s

    def http_headers(self) -> dict[str, str]:
        return {"Retry-After": str(self.retry_after_s)}


class PartNotFound(ActFlexError):
    """Perception or matching could not find the part in the camera image."""

    reason = "part_not_found"


class PartMissing(PartNotFound):
    """Matching found the step's part absent: the job pauses and asks a person."""

    reason = "missing_part"

    def __init__(self, message: str, *, part: dict, frame_sha256: str | None,
                 kind: str = "missing_part"):
        super().__init__(message, reason=kind)
        self.part, self.frame_sha256, self.kind = part, frame_sha256, kind


class MarkerNotFound(ActFlexError):
    """The ArUco marker is not visible, so pixels cannot be turned into robot coordinates."""

    reason = "marker_not_found"


class InvalidModelOutput(ActFlexError):
    """A module's answer failed validation on every attempt."""

    reason = "invalid_model_output"
    http_status = 422


class DecodeFailed(ActFlexError):
    """The drawing decoder found no parts to remove."""

    reason = "decode_failed"
    http_status = 422


class MotionFailed(ActFlexError):
    """Execution failed; reason is one of unreachable, no_path, grip_failed, dropped."""

    reason = "motion_failed"


class RuleViolation(ActFlexError):
    """An action broke the cell's rules (app/pipeline/rules.py) and was not executed."""

    reason = "rule_violation"


class SafetyStop(ActFlexError):
    """A person pressed stop: motion halted mid-action; the job parks until resumed."""

    reason = "safety_stop"


class Cancelled(ActFlexError):
    """The job was cancelled while running."""

    reason = "cancelled"


class ModelUnavailable(ActFlexError):
    """A model server could not deliver an answer: down, hung past the deadline, refusing the
    request, rate limiting beyond the deadline, or sending an oversized or malformed reply.

    `attempts` lists each HTTP attempt ({"error", "latency_ms", "body"}) so the recorder can
    put every one of them in the trace.
    """

    reason = "model_unavailable"
    http_status = 502

    def __init__(self, message: str = "", *, reason: str | None = None,
                 attempts: list[dict] | None = None):
        super().__init__(message, reason=reason)
        self.attempts = attempts or []
