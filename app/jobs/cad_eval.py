"""`actflex eval-cad DIR`: decode a folder of drawings and score them with the paper's rubric.

Here rather than in app.sim because it runs the goal module (app.llm), which the simulator
package must not import."""

from __future__ import annotations

import json
from pathlib import Path

from app.sim.cad_eval import rubric_score

DEFAULT_TASK = "Disassemble the product"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def evaluate_dir(folder: str | Path) -> list[dict]:
    """Decode every drawing in `folder` that has a ground-truth JSON next to it and score it.

    A drawing `X.png` (or .jpg) is scored against `X.json` ({components, colors, task?}); a
    drawing the decoder cannot read scores as if nothing was found."""
    from app.errors import ActFlexError
    from app.llm.symbolic.goal import decode_drawing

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
        try:
            plan = decode_drawing(image.read_bytes(), task)
            components, colors, error = plan["components"], plan["colors"], None
        except ActFlexError as exc:
            components, colors, error = [], [], str(exc)
        rows.append({"image": image.name, "task": task, "truth": truth["components"],
                     "truth_colors": truth["colors"], "components": components,
                     "colors": colors, "score": rubric_score(components, colors, truth),
                     "error": error})
    return rows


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
