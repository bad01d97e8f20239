"""The trace recorder: every module call goes through `ModuleCaller.call`, which prepares the
images for the model (resizing, coordinate convention), asks the provider, reads the JSON
leniently (`app.llm.answers`: each repair is named in the row), maps its coordinates back to
original pixels, validates it against the schema and the world, re-asks with the reason in the
model's own coordinates on failure (with the refused point marked on the image, when the check
names one), and hands one trace row per attempt to a sink (the jobs layer stores it)."""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import Future, wait
from dataclasses import dataclass, field
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from app.errors import ActFlexError, Halt, InvalidModelOutput, ModelUnavailable, SafetyStop
from app.llm.ahead import SentAhead, asked
from app.llm.answers import parse_answer
from app.llm.base import ImageInput, ModelOptions, ModuleRequest, ModuleResponse, Provider
from app.llm.grounding import understood, wants_point
from app.llm.images import POINT_FIELDS, Prepared, marked, prepare
from app.llm.registry import Registry

T = TypeVar("T", bound=BaseModel)
TraceSink = Callable[[dict[str, Any]], int]
ImageSink = Callable[[bytes], str]  # stores an image, returns its sha256
# How often a call waiting for its provider looks at the safety-stop signal.
HALT_POLL_S = 0.01


@dataclass
class Rejection:
    """Why an answer was refused, and the point (original pixels) to mark on the re-asked image."""

    message: str
    mark: tuple[float, float] | None = None

    def __str__(self) -> str:
        return self.message


# A world check gets the parsed answer and the model's view of the image (`Prepared`: it
# formats pixels in the model's own convention) and returns None if the answer is plausible.
WorldCheck = Callable[[Any, Prepared], "str | Rejection | None"]


def extract_json(text: str) -> Any:
    """The JSON value in a model's answer (fences, prose and broken JSON repaired)."""
    return parse_answer(text)[0]


@dataclass
class Prompt:
    """A rendered prompt and where it came from."""

    template: str
    version: str
    text: str


@dataclass
class _Call:
    """One module call's fixed parts, shared by its attempts."""

    module: str
    provider: Provider
    model: str
    prompt: Prompt
    schema: type[BaseModel]
    json_schema: dict[str, Any]
    options: ModelOptions
    images: list[ImageInput]  # as the caller gave them (their hashes go into the trace)
    sent: Prepared  # as the model is sent them
    step_index: int | None
    occurrence: int
    check: WorldCheck | None


@dataclass
class ModuleCaller:
    """Calls modules for one job and records each attempt through `sink`.

    `attempt` in the trace counts every exchange of one module call: HTTP attempts that failed
    (a 500 that was retried, a timeout) and re-asks after an invalid answer alike.
    """

    registry: Registry
    sink: TraceSink
    retries: int = 2
    job_id: str | None = None
    save_image: ImageSink | None = None  # where marked re-ask images are stored
    # A safety stop: with it set, a call in flight is abandoned (SafetyStop) and none starts.
    halt: Halt | None = None
    on_phase: Callable[[str], None] | None = None  # told "model:<module>", then "loop"
    _occurrences: dict[tuple[str, int | None], int] = field(default_factory=dict)
    _ahead: SentAhead = field(default_factory=SentAhead)  # requests sent before their call

    def call(self, *, module: str, model_id: str, prompt: Prompt, schema: type[T],
             images: list[ImageInput] | None = None, context: dict[str, Any] | None = None,
             step_index: int | None = None, check: WorldCheck | None = None) -> T:
        """Ask `model_id` for module `module`'s answer and return it validated as `schema`."""
        c = self._begin(module, model_id, prompt, schema, images or [], context, step_index,
                        check)
        base_text = prompt.text + c.sent.note
        text, attempt, problem = base_text, 0, None
        to_send = c.sent.images
        rejections: list[str] = []
        for ask in range(self.retries + 1):
            if self.halt is not None and self.halt.is_set():
                raise SafetyStop(f"stopped by request before the {module} call")
            request = self._request(c, text, to_send, context)
            row = self._row(c, text, to_send)
            sent = self._ahead.take(request) if ask == 0 else None
            response, attempt = self._exchange(c, request, row, attempt, sent)
            parsed, problem = self._judge(c, response, row)
            if problem is None:
                self.sink({**row, "ok": True, "parsed": parsed.model_dump(mode="json")})
                return parsed
            reason = str(problem)
            self.sink({**row, "ok": False, "validation_errors": [reason],
                       "parsed": parsed.model_dump(mode="json") if parsed else None})
            rejections.append(reason)
            to_send, note = self._marked_images(c.sent, problem)
            text = f"{base_text}\n\n{_rejected(rejections)}{note}" \
                "Answer again with JSON only, matching the schema."
        raise InvalidModelOutput(f"{module}: no valid answer after {self.retries + 1} attempts; "
                                 f"last error: {problem}")

    def ask_ahead(self, *, module: str, model_id: str, prompt: Prompt, schema: type[T],
                  images: list[ImageInput] | None = None, context: dict[str, Any] | None = None,
                  step_index: int | None = None, **_check: Any) -> None:
        """Send the first request of a call expected next without waiting for it; the `call`
        that makes the same request takes its answer (app/llm/ahead.py)."""
        c = self._begin(module, model_id, prompt, schema, images or [], context, step_index,
                        None, count=False)
        text = prompt.text + c.sent.note
        self._ahead.send(c.provider, self._request(c, text, c.sent.images, context), c.model,
                         self._row(c, text, c.sent.images))

    def settle_ahead(self, step_index: int | None = None) -> None:
        """Record every request sent ahead for step `step_index` (None: any) that no call
        took (not used), and forget them."""
        for row in self._ahead.settle(step_index):
            self.sink(row)

    def _begin(self, module: str, model_id: str, prompt: Prompt, schema: type[BaseModel],
               images: list[ImageInput], context: dict[str, Any] | None,
               step_index: int | None, check: WorldCheck | None, count: bool = True) -> _Call:
        """What stays the same over one module call's attempts: the model, its options, the
        call's occurrence in its step and the images as the model is sent them (`count`
        False: the occurrence is the next call's, not counted)."""
        provider, model = self.registry.resolve(model_id)
        options = self.registry.options(model_id)
        occurrence = self._occurrences.get((module, step_index), 0)
        if count:
            self._occurrences[(module, step_index)] = occurrence + 1
        json_schema = schema.model_json_schema()
        sent = prepare(images, options, wants_points=bool(
            POINT_FIELDS.keys() & json_schema.get("properties", {}).keys()))
        return _Call(module, provider, model, prompt, schema, json_schema, options, images, sent,
                     step_index, occurrence, check)

    def _request(self, c: _Call, text: str, to_send: list[ImageInput],
                 context: dict[str, Any] | None) -> ModuleRequest:
        """The request of one attempt."""
        return ModuleRequest(module=c.module, prompt=text, images=to_send, schema=c.json_schema,
                             context=context or {}, options=c.options, step_index=c.step_index,
                             occurrence=c.occurrence)

    def _row(self, c: _Call, text: str, to_send: list[ImageInput]) -> dict[str, Any]:
        """The trace row of one attempt, before its outcome."""
        # Image hashes are the originals' (the blobs the trace can serve), or the marked
        # copy's when a re-ask sent one (stored through `save_image`).
        hashes = [i.sha256 for i in c.images]
        if to_send is not c.sent.images and to_send:
            hashes[0] = to_send[0].sha256
        return {
            "job_id": self.job_id, "step_index": c.step_index, "module": c.module,
            "provider": c.provider.name, "model": c.model, "template": c.prompt.template,
            "template_version": c.prompt.version, "prompt": text,
            "image_hashes": hashes,
            "options": c.options.model_dump(mode="json", exclude_defaults=True)}

    def _exchange(self, c: _Call, request: ModuleRequest, row: dict[str, Any], attempt: int,
                  sent: Future[ModuleResponse] | None = None) -> tuple[ModuleResponse, int]:
        """The provider's response (`sent`: the answer to the same request sent ahead) and
        the attempt number it is; failed HTTP attempts and calls that end in an error are
        recorded (and the error raised)."""
        start = time.perf_counter()
        try:
            response: ModuleResponse = self._execute(c.provider, request, c.model, sent)
        except SafetyStop as exc:
            self.sink({**row, "attempt": attempt + 1, "ok": False,
                       "validation_errors": [f"{exc.reason}: {exc}"],
                       "latency_ms": _ms(start)})
            raise
        except ModelUnavailable as exc:
            failures = exc.attempts or [{"error": str(exc), "latency_ms": _ms(start)}]
            self._record_failures(row, failures, attempt, exc.reason)
            raise
        except ActFlexError as exc:
            # A deterministic refusal (e.g. the part is not in the image): asking again
            # would give the same answer, so record it and let the loop fail the step.
            self.sink({**row, "attempt": attempt + 1, "ok": False,
                       "validation_errors": [f"{exc.reason}: {exc}"],
                       "latency_ms": _ms(start)})
            raise
        attempt = self._record_failures(row, response.failed_attempts, attempt,
                                        ModelUnavailable.reason)
        attempt += 1
        price = self.registry.price(f"{c.provider.name}:{c.model}")
        row.update(attempt=attempt, raw_response=response.text,
                   latency_ms=response.latency_ms, tokens_in=response.tokens_in,
                   tokens_out=response.tokens_out, tokens_cached=response.tokens_cached,
                   finish_reason=response.finish_reason, response_model=response.response_model,
                   cost=price.cost(response.tokens_in, response.tokens_out,
                                   response.tokens_cached) if price else None)
        return response, attempt

    def _judge(self, c: _Call, response: ModuleResponse,
               row: dict[str, Any]) -> tuple[Any, str | Rejection | None]:
        """The answer read, mapped to original pixels and validated, and why it is refused
        (None: accepted); the JSON repairs it needed go into the row."""
        repairs: list[str] = []
        try:
            value, repairs = parse_answer(response.text, c.json_schema)
            if wants_point(c.json_schema):  # a grounding model's own shape of a point
                value, shaped = understood(value, c.options.point_order)
                repairs += shaped
            parsed = c.schema.model_validate(c.sent.to_original(value))
            problem = c.check(parsed, c.sent) if c.check else None
        except (ValueError, ValidationError, RecursionError) as exc:  # deep nesting
            parsed, problem = None, _short(exc)
        if repairs:
            row["repairs"] = repairs
        return parsed, problem

    def _execute(self, provider: Provider, request: ModuleRequest, model: str,
                 sent: Future[ModuleResponse] | None = None) -> ModuleResponse:
        """The provider's answer (`sent`: already asked for). With a halt signal the provider
        runs on a side thread, so a safety stop abandons the call at once (SafetyStop); its
        answer, if it ever comes, is dropped with the thread and never acted on."""
        self._phase(f"model:{request.module}")
        try:
            if sent is None and self.halt is None:
                return provider.execute(request, model)
            answer = sent or asked(provider, request, model)
            while not wait([answer], timeout=HALT_POLL_S).done:
                if self.halt is not None and self.halt.is_set():
                    raise SafetyStop(f"stopped by request during the {request.module} call; "
                                     "its answer is ignored")
            return answer.result()
        finally:
            self._phase("loop")

    def _phase(self, name: str) -> None:
        if self.on_phase is not None:
            self.on_phase(name)

    def _marked_images(self, sent: Prepared, problem: Any) -> tuple[list[ImageInput], str]:
        """The images for a re-ask: the first marked where the refused answer pointed."""
        if not (isinstance(problem, Rejection) and problem.mark and sent.images):
            return sent.images, ""
        point = sent.sent_point(*problem.mark)
        copy = marked(sent.images[0], point)
        if self.save_image is not None:
            self.save_image(copy.png)
        note = ("The attached image marks your previous point with a magenta ring and cross; "
                "look again.\n")
        return [copy, *sent.images[1:]], note

    def _record_failures(self, row: dict[str, Any], failures: list[dict[str, Any]],
                         attempt: int, reason: str) -> int:
        """One trace row per failed HTTP attempt; returns the last attempt number used."""
        for failure in failures:
            attempt += 1
            errors = [f"{reason}: {failure['error']}"]
            if failure.get("body"):
                errors.append(f"response body: {failure['body']}")
            self.sink({**row, "attempt": attempt, "ok": False, "validation_errors": errors,
                       "latency_ms": failure.get("latency_ms") or 0.0})
        return attempt


def _rejected(reasons: list[str]) -> str:
    """Every rejection so far, for the re-ask: with only the last one, a model that answers
    deterministically would be asked the same question twice and repeat itself."""
    if len(reasons) == 1:
        return f"Your previous answer was rejected: {reasons[0]}\n"
    listed = "".join(f"{i}. {r}\n" for i, r in enumerate(reasons, 1))
    return f"Your previous answers were rejected, in order:\n{listed}"


def _ms(start: float) -> float:
    return (time.perf_counter() - start) * 1000


def _short(exc: Exception) -> str:
    """A validation error in one line."""
    if isinstance(exc, ValidationError):
        return "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
    return str(exc)
