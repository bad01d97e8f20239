"""`actflex eval-cad DIR [--model ID ...]`: decode a folder of drawings with one or more models
and score them with the paper's rubric.

Here rather than in app.sim because it runs the goal module (app.llm), which the simulator
package must not import."""

from __future__ import annotations

import hashlib
import json
import statistics
import time
from pathlib import Path

from app.config import Settings
from app.errors import ActFlexError
from app.llm.base import ImageInput
from app.llm.recorder import ModuleCaller
from app.llm.registry import build_registry
from app.pipeline.loop import JobInput, decode_plan
from app.sim.cad_eval import rubric_score

DEFAULT_TASK = "Disassemble the product"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def evaluate_dir(folder: str | Path, model_id: str = "symbolic", *,
                 settings: Settings | None = None) -> list[dict]:
    """Decode every drawing in `folder` that has a ground-truth JSON next to it and score it.

    A drawing `X.png` (or .jpg) is scored against `X.json` ({components, colors, task?}) with
    the goal module on `model_id`, as a job would run it (re-asks and checks included); a
    drawing the model cannot read (or a server that fails) scores as if nothing was found."""
    registry = build_registry(settings or Settings())
    caller = ModuleCaller(registry=registry, sink=lambda _row: 0, retries=(
        settings or Settings()).model_retries)
    rows = []
    for truth_path in sorted(Path(folder).glob("*.json")):
        image = next((truth_path.with_suffix(s) for s in IMAGE_SUFFIXES
                      if truth_path.with_suffix(s).exists()), None)
        if image is None:
            continue
        truth = json.loads(truth_path.read_text())
        if "components" not in truth:
            continue
        task = truth.get("task") or DEFAULT_TASK
        data = image.read_bytes()
        job = JobInput(task=task, cad=ImageInput(png=data, sha256=hashlib.sha256(data)
                                                 .hexdigest()), models={"goal": model_id})
        started = time.perf_counter()
        try:
            plan = decode_plan(job, caller)
            components, colors, error = plan.components, plan.colors, None
        except ActFlexError as exc:
            components, colors, error = [], [], f"{exc.reason}: {exc}"
        rows.append({"image": image.name, "task": task, "model": model_id,
                     "truth": truth["components"], "truth_colors": truth["colors"],
                     "components": components, "colors": colors,
                     "score": rubric_score(components, colors, truth), "error": error,
                     "latency_ms": round((time.perf_counter() - started) * 1000, 1)})
    return rows


def format_comparison(results: dict[str, list[dict]]) -> str:
    """One table for several models: a score column per model, then mean, latency, failures."""
    models = list(results)
    width = max(12, *(len(m) for m in models))
    summary = {
        "mean": lambda rows: f"{_mean([r['score'] for r in rows]):.3f}",
        "worst": lambda rows: f"{min(r['score'] for r in rows):.3f}",
        "median ms": lambda rows: f"{statistics.median(r['latency_ms'] for r in rows):.0f}",
        "failures": lambda rows: str(sum(1 for r in rows if r["error"])),
    }
    lines = [f"{'image':28s} " + " ".join(f"{m:>{width}s}" for m in models)]
    for i, row in enumerate(results[models[0]]):
        lines.append(f"{row['image']:28s} " + " ".join(
            f"{results[m][i]['score']:>{width}.3f}" for m in models))
    for label, cell in summary.items():
        lines.append(f"{label:28s} " + " ".join(f"{cell(results[m]):>{width}s}" for m in models))
    return "\n".join(lines)


def _mean(values: list[float]) -> float:
    return sum(values) / len(values) if values else float("nan")


def format_table(rows: list[dict]) -> str:
    """A plain-text table: image, true and found parts, score; then the mean."""
    lines = [f"{'image':28s} {'score':>6s}  true -> decoded"]
    for r in rows:
        true = ", ".join(f"{c} {n}" for n, c in zip(r["truth"], r["truth_colors"], strict=True))
        got = ", ".join(f"{c} {n}" for n, c in zip(r["components"], r["colors"], strict=False))
        lines.append(f"{r['image']:28s} {r['score']:6.3f}  [{true}] -> [{got or r['error']}]")
    mean = sum(r["score"] for r in rows) / len(rows) if rows else float("nan")
    lines.append(f"{'mean of ' + str(len(rows)):28s} {mean:6.3f}")
    return "\n".join(lines)
