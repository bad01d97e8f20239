"""The one exception hierarchy: modules raise these, the worker turns them into failed steps with
their `reason`, and the API maps them to HTTP statuses."""

from __future__ import annotations


class ActFlexError(Exception):
    """Base class; `reason` is the short machine-readable code stored on a step or job."""

    reason = "error"

    def __init__(self, message: str = "", *, reason: str | None = None):
        super().__init__(message or self.reason)
        if reason:
            self.reason = reason


class BadInput(ActFlexError):
    """A request the user can fix (400/422)."""

    reason = "bad_input"


class NotFound(ActFlexError):
    """An unknown id or name (404)."""

    reason = "not_found"


class Conflict(ActFlexError):
    """The resource is in the wrong state for this request (409)."""

    reason = "conflict"


class TooLarge(ActFlexError):
    """An upload over the size or pixel limits (413)."""

    reason = "too_large"


class UnsupportedMedia(ActFlexError):
    """An upload that is not a PNG or JPEG by content (415)."""

    reason = "unsupported_media_type"


class Unauthorized(ActFlexError):
    """No key, or a key that is unknown or revoked, while the service has keys (401)."""

    reason = "unauthorized"


class Forbidden(ActFlexError):
    """A key whose role may not do this, or a request from a foreign origin or host (403)."""

    reason = "forbidden"


class QueueFull(ActFlexError):
    """Admission control: the queue, or this key's share of it, is full (429)."""

    reason = "queue_full"

    def __init__(self, message: str, *, retry_after_s: int):
        super().__init__(message)
        self.retry_after_s = retry_after_s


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


class DecodeFailed(ActFlexError):
    """The drawing decoder found no parts to remove."""

    reason = "decode_failed"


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

    def __init__(self, message: str = "", *, reason: str | None = None,
                 attempts: list[dict] | None = None):
        super().__init__(message, reason=reason)
        self.attempts = attempts or []
