"""The one exception hierarchy, in families (the way httpx groups its errors).

- `RequestError`: a request the caller can mend (bad input, unknown id, wrong state, no access,
  too much at once). The API's edge (app/api/problems.py) maps each class to an HTTP status.
- `StageError`: a stage of the loop could not do its work; the step fails with its `reason`.
- `Interrupted`: somebody or something stopped the work on purpose (a safety stop, a pause, a
  cancel, a worker shutting down). Not a failure: the job parks, pauses or ends as asked.
- `StoreError`: the store refused (a lease lost to another worker, a schema from another version).

Every class has `reason`, the short machine-readable code stored on a step or job.
"""

from __future__ import annotations

from typing import Protocol


class ActFlexError(Exception):
    """Base class; `reason` is the short code stored on a step or job."""

    reason = "error"

    def __init__(self, message: str = "", *, reason: str | None = None):
        super().__init__(message or self.reason)
        if reason:
            self.reason = reason


# ---- requests the caller can mend ---------------------------------------------------------


class RequestError(ActFlexError):
    """A request that cannot be served as sent."""


class BadInput(RequestError):
    """A request the user can fix."""

    reason = "bad_input"


class NotFound(RequestError):
    """An unknown id or name."""

    reason = "not_found"


class Conflict(RequestError):
    """The resource is in the wrong state for this request."""

    reason = "conflict"


class TooLarge(RequestError):
    """An upload over the size or pixel limits."""

    reason = "too_large"


class UnsupportedMedia(RequestError):
    """An upload that is not a PNG or JPEG by content."""

    reason = "unsupported_media_type"


class Unauthorized(RequestError):
    """No key, or a key that is unknown or revoked, while the service has keys."""

    reason = "unauthorized"


class Forbidden(RequestError):
    """A key whose role may not do this, or a request from a foreign origin or host."""

    reason = "forbidden"


class Overloaded(RequestError):
    """The server holds as much as it will; `retry_after_s` says when to try again."""

    reason = "overloaded"

    def __init__(self, message: str, *, retry_after_s: int = 5):
        super().__init__(message)
        self.retry_after_s = retry_after_s


class QueueFull(Overloaded):
    """Admission control: the queue, or this key's share of it, is full."""

    reason = "queue_full"


class Busy(Overloaded):
    """The server holds as much of something as it will (event streams, decodes)."""

    reason = "busy"


# ---- a stage could not do its work --------------------------------------------------------


class StageError(ActFlexError):
    """A stage of the loop failed; the step or job fails with `reason`."""


class PartNotFound(StageError):
    """Perception or matching could not find the part in the camera image."""

    reason = "part_not_found"


class PartMissing(PartNotFound):
    """Matching found the step's part absent: the job pauses and asks a person."""

    reason = "missing_part"

    def __init__(self, message: str, *, part: dict, frame_sha256: str | None,
                 kind: str = "missing_part"):
        super().__init__(message, reason=kind)
        self.part, self.frame_sha256, self.kind = part, frame_sha256, kind


class MarkerNotFound(StageError):
    """The ArUco marker is not visible, so pixels cannot be turned into robot coordinates."""

    reason = "marker_not_found"


class InvalidModelOutput(StageError):
    """A module's answer failed validation on every attempt."""

    reason = "invalid_model_output"


class DecodeFailed(StageError):
    """The drawing decoder found no parts to remove."""

    reason = "decode_failed"


class MotionFailed(StageError):
    """Execution failed; reason is one of unreachable, no_path, grip_failed, dropped, ..."""

    reason = "motion_failed"


class RuleViolation(StageError):
    """An action broke the cell's rules (app/pipeline/rules.py) and was not executed."""

    reason = "rule_violation"


class StepSkipped(StageError):
    """A rule from the knowledge library forbids the step's part; the step is skipped."""

    reason = "rule"


class Reorder(StageError):
    """Not a failure: the rehearsal predicted the step's pick fails while something a later
    step removes rests on the part, so step `ahead` runs first (app/pipeline/step.py)."""

    reason = "reorder"

    def __init__(self, ahead: int):
        super().__init__(f"step {ahead} first")
        self.ahead = ahead


class ModelUnavailable(StageError):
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


# ---- the work was interrupted on purpose --------------------------------------------------


class Interrupted(ActFlexError):
    """Work stopped because somebody asked; the job's state says what happens next."""


class Halt(Protocol):
    """The signal a safety stop sets (a threading.Event, or anything that says it is set)."""

    def is_set(self) -> bool: ...


class SafetyStop(Interrupted):
    """A person pressed stop: motion halted mid-action; the job parks until resumed."""

    reason = "safety_stop"


class PauseRequested(Interrupted):
    """A user asked to pause the job; it parks at the next step boundary."""

    reason = "paused"


class Cancelled(Interrupted):
    """The job was cancelled while running."""

    reason = "cancelled"


class WorkerStopping(Interrupted):
    """The worker was asked to shut down; the job goes back to the queue at a step boundary."""

    reason = "worker_stopping"


# ---- the store refused --------------------------------------------------------------------


class StoreError(ActFlexError):
    """The store cannot do what was asked."""


class LeaseLost(StoreError):
    """The worker no longer owns the job (its lease expired and another worker took it)."""

    reason = "lease_lost"


class SchemaMismatch(StoreError):
    """The database's revision is not the one this code was written for."""

    reason = "schema_mismatch"


def by_name(name: str) -> type[ActFlexError]:
    """The class of that name in this module (ActFlexError for an unknown one)."""
    found = globals().get(name)
    return found if isinstance(found, type) and issubclass(found, ActFlexError) else ActFlexError
