"""What the fake model servers (app/bench/fake_models.py) answer, from the request alone: the
module is read from the schema sent, the inputs from the prompt text, and the pixels from the
image attached, then the symbolic solvers compute the answer, which is written in the model's
coordinate convention for the image it was sent and, if asked, wrapped in a code fence or prose.

`Faults` makes the answers as imperfect as a small vision model's (seeded, so a run repeats):
keypoint noise, points and boxes on the wrong object (the marker, a part of another colour, the
image's edge), boxes that cut the part or overrun the image, broken, list-wrapped or quoted-
number JSON, the wrong coordinate convention, actions aimed elsewhere, and slow answers. The
draw for each request comes from a hash of the seed and the request, so a re-ask (whose prompt
carries the rejection) draws anew while a repeated run draws the same.
"""

from __future__ import annotations

import hashlib
import json
import random
import re
import time
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from app.llm.images import from_original_point
from app.llm.symbolic.action import generate_action
from app.llm.symbolic.entity import extract_entity
from app.llm.symbolic.goal import decode_drawing
from app.llm.symbolic.matching import match
from app.llm.symbolic.perception import grip_point, locate
from app.vision.colors import HSV_RANGES, canonical
from app.vision.segment import blobs, color_mask

NUM = r"(-?\d+(?:\.\d+)?(?:e-?\d+)?)"
VISION = {"goal", "perception", "matching"}


def infer_module(schema: dict | None, prompt: str) -> str:
    """Which module is asking, from the schema's fields (or the prompt when none was sent)."""
    props = set((schema or {}).get("properties", {}))
    text = prompt.lower()
    for module, field, phrase in (("goal", "disassembly_steps", "disassembly_steps"),
                                  ("perception", "point_2d", "point_2d"),
                                  ("matching", "missing", '"missing"'),
                                  ("action", "move_from", "move_from"),
                                  ("entity", "name", "name the one physical object")):
        if field in props or (not props and phrase in text):
            return module
    raise ValueError("cannot tell which module this request is for")


def decode(data: bytes) -> np.ndarray:
    """RGB pixels of an encoded image."""
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def solve(module: str, prompt: str, images: list[bytes], coords: str) -> dict[str, Any]:
    """The answer a good model would give, computed from the request."""
    def grab(pattern: str) -> re.Match:
        found = re.search(pattern, prompt)
        if not found:
            raise ValueError(f"prompt lacks {pattern!r}")
        return found

    if module == "goal":
        return decode_drawing(images[0], grab(r"Task from the operator: (.+)").group(1))
    if module == "entity":
        return extract_entity(grab(r"Instruction: (.+)").group(1).strip())
    if module == "matching":
        names = [n.strip() for n in grab(r"Parts the next step needs: (.+)").group(1).split(",")]
        return match(decode(images[0]), [{"name": n, "color": None} for n in names])
    if module == "perception":
        found = grab(r"remove the (.+?) \(([^)]*)\)\.")
        words, kind = found.group(1).split(), found.group(2)
        color = words[0] if len(words) > 1 and canonical(words[0]) in HSV_RANGES else None
        name = " ".join(words[1:] if color else words)
        rgb = decode(images[0])
        answer = locate(rgb, {"name": name, "color": color, "type": kind})
        size = (rgb.shape[1], rgb.shape[0])
        u, v = from_original_point(*answer["point_2d"], coords, size, size)
        u0, v0 = from_original_point(*answer["bbox_2d"][:2], coords, size, size)
        u1, v1 = from_original_point(*answer["bbox_2d"][2:], coords, size, size)
        return {**answer, "point_2d": [u, v], "bbox_2d": [u0, v0, u1, v1]}
    if module == "action":
        x, y, z = map(float, grab(rf"x {NUM}, y {NUM}, z {NUM} \(top surface\)").groups())
        deposit = tuple(map(float, grab(rf"goes to x {NUM}, y {NUM}, z {NUM}").groups()))
        tool = float(grab(rf"Start the pick {NUM} m above").group(1))
        primitives = [p.strip() for p in grab(r"Primitives it supports: (.+)").group(1)
                      .split(",")]
        entity = json.loads(grab(r"Object: (\{.*\})").group(1))
        return generate_action(entity, (x, y, z), deposit, tool, primitives)
    raise ValueError(module)


def _target_colour(prompt: str) -> str | None:
    """The colour word of the perception prompt's target, if it names one."""
    found = re.search(r"remove the (.+?) \(", prompt)
    words = found.group(1).split() if found else []
    return words[0] if len(words) > 1 and canonical(words[0]) in HSV_RANGES else None


def wrap(module: str, answer: dict, style: str | None) -> str:
    """The answer as a chatty model might write it."""
    return wrap_text(module, json.dumps(answer), style)


def wrap_text(module: str, text: str, style: str | None) -> str:
    """JSON text inside the prose or fence a chatty model puts around it."""
    if style == "mixed":  # vary by module, so one job exercises every extraction path
        style = {"goal": "fence", "perception": "prose", "action": "fence"}.get(module)
    if style == "fence":
        return f"Here is the plan.\n```json\n{text}\n```"
    if style == "prose":
        return f"The answer is {text}. Let me know if you need anything else."
    return text


@dataclass(frozen=True)
class Faults:
    """How imperfect the server's answers are: probabilities per answer, noise in pixels."""

    seed: int = 0
    keypoint_noise_px: float = 0.0  # Gaussian noise (sigma, per axis) on point_2d
    wrong_object: float = 0.0  # point and box on the marker, another colour or the edge
    bad_box: float = 0.0  # a box that cuts the part to a corner or overruns the image
    broken_json: float = 0.0  # a trailing comma, or the closing brackets cut off
    quoted_numbers: float = 0.0  # numbers written as strings
    list_wrapped: float = 0.0  # the object inside a one-element list
    # A keypoint in a grounding model's own shape: a box and no point, `point`/`center`/
    # `points`/x and y instead of point_2d, named box corners (app/llm/grounding.py)
    other_shape: float = 0.0
    wrong_coords: float = 0.0  # pixels where a normalised convention was asked, or back
    bad_action: float = 0.0  # move_to somewhere other than the deposit, or a long drag
    slow_s: float = 0.0  # seconds to wait before each answer
    # The drawing misread: at most this many copies of a part that repeats (0: as drawn),
    # and parts left out altogether (by name, e.g. ("lid",)), in the plan's components,
    # colours and steps alike.
    plan_copies: int = 0
    plan_forgets: tuple[str, ...] = ()

    def rng(self, prompt: str, images: list[bytes]) -> random.Random:
        """The draw for one request: the seed and the request's own content."""
        digest = hashlib.sha256(str(self.seed).encode() + prompt.encode())
        for image in images:
            digest.update(hashlib.sha256(image).digest())
        return random.Random(digest.hexdigest())


def misread_plan(plan: dict[str, Any], copies: int, forgets: tuple[str, ...]) -> dict[str, Any]:
    """The plan a model that under-counts gives: repeats cut to `copies`, `forgets` dropped."""
    def keep(name: str, seen: dict[str, int]) -> bool:
        seen[name] = seen.get(name, 0) + 1
        return name not in forgets and (not copies or seen[name] <= copies)

    parts: dict[str, int] = {}
    kept = [i for i, name in enumerate(plan["components"]) if keep(name, parts)]
    steps: dict[str, int] = {}
    return {**plan, "components": [plan["components"][i] for i in kept],
            "colors": [plan["colors"][i] for i in kept],
            "disassembly_steps": [t for t in plan["disassembly_steps"]
                                  if keep(t.split()[-1], steps)]}


def _other_objects(rgb: np.ndarray, color: str | None) -> list[tuple[list[float], list[float]]]:
    """(point, box) of things a confused model points at: the marker, other colours' blobs."""
    found = []
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    corners, ids, _ = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)).detectMarkers(gray)
    if ids is not None and len(ids) and len(corners):
        quad = corners[0].reshape(4, 2)
        (u0, v0), (u1, v1) = quad.min(axis=0), quad.max(axis=0)
        found.append(([float(quad[:, 0].mean()), float(quad[:, 1].mean())],
                      [float(u0), float(v0), float(u1), float(v1)]))
    target = canonical(color) if color else None
    for name in HSV_RANGES:
        if name == target or name in ("black", "white"):  # the marker's colours, the table
            continue
        for blob in blobs(color_mask(rgb, name), 150)[:2]:
            # A point on the blob itself (a ring's centroid would lie on what it surrounds).
            found.append((list(grip_point(blob.mask)), [float(c) for c in blob.bbox]))
    return found


def perturb_keypoint(answer: dict, rgb: np.ndarray, color: str | None, faults: Faults,
                     rng: random.Random) -> dict:
    """A perception answer as a noisy model gives it (original pixels in, original pixels out)."""
    h, w = rgb.shape[:2]
    point, box = list(answer["point_2d"]), list(answer["bbox_2d"])
    if rng.random() < faults.wrong_object:
        others = _other_objects(rgb, color)
        if others and rng.random() < 0.75:
            point, box = (list(x) for x in rng.choice(others))
        else:  # an edge of the image
            point = [rng.choice([rng.uniform(0, 8), rng.uniform(w - 8, w - 1)]),
                     rng.uniform(0, h - 1)]
            box = [point[0] - 20, point[1] - 20, point[0] + 20, point[1] + 20]
    sigma = faults.keypoint_noise_px
    point = [point[0] + rng.gauss(0, sigma), point[1] + rng.gauss(0, sigma)]
    if rng.random() < faults.bad_box:
        u0, v0, u1, v1 = box
        if rng.random() < 0.5:  # a box over one corner of the part
            box = [u0, v0, u0 + (u1 - u0) / 3, v0 + (v1 - v0) / 3]
        else:  # a box running past the image
            box = [u0 - 0.5 * w, v0 - 40, u1 + 0.5 * w, v1 + 0.5 * h]
    return {**answer, "point_2d": point, "bbox_2d": box}


def perturb_action(answer: dict, rng: random.Random) -> dict:
    """An action aimed somewhere the cell's rules forbid."""
    x, y, z = answer["move_to"]
    if rng.random() < 0.5:
        return {**answer, "move_to": [x + rng.uniform(-0.4, 0.4), y - rng.uniform(0.2, 0.6), z]}
    fx, fy, fz = answer["move_from"]
    return {**answer, "type": "drag", "move_to": [fx + 0.5, fy, fz]}


def reshaped(answer: dict, rng: random.Random) -> dict:
    """The keypoint as one of the shapes grounding models answer in (same point and box)."""
    (u, v), (u0, v0, u1, v1), label = answer["point_2d"], answer["bbox_2d"], answer["label"]
    shapes = [
        {"bbox": [u0, v0, u1, v1], "label": label},  # a box and no point
        {"point": [u, v], "name": label, "box_2d": [u0, v0, u1, v1]},
        {"x": u, "y": v, "label": label},
        {"points": [[u, v]], "label": label},
        {"center": {"x": u, "y": v},
         "bounding_box": {"xmin": u0, "ymin": v0, "xmax": u1, "ymax": v1}, "object": label},
    ]
    return {**rng.choice(shapes), **({"visible": answer["visible"]}
                                     if "visible" in answer else {})}


def garble(module: str, answer: dict, faults: Faults, rng: random.Random) -> str:
    """The answer's text with the formatting faults a small model makes."""
    value: Any = answer
    if rng.random() < faults.quoted_numbers:
        value = {k: [str(round(c, 1)) for c in v] if isinstance(v, list) and v
                 and all(isinstance(c, int | float) for c in v) else v for k, v in value.items()}
    if rng.random() < faults.list_wrapped:
        value = [value]
    text = json.dumps(value)
    if rng.random() < faults.broken_json:
        if rng.random() < 0.5:
            text = re.sub(r"\]", ", ]", text, count=1)  # a trailing comma
        else:
            text = text.rstrip("]}")  # cut off before the closing brackets
    return text


def answer_text(module: str, prompt: str, images: list[bytes], coords: str, style: str | None,
                faults: Faults | None) -> str:
    """The answer's text: a good model's, made as imperfect as `faults` says."""
    if faults is None:
        return wrap(module, solve(module, prompt, images, coords), style)
    rng = faults.rng(prompt, images)
    if faults.slow_s:
        time.sleep(faults.slow_s)
    if rng.random() < faults.wrong_coords:
        coords = "pixels" if coords != "pixels" else "norm1000"
    answer = solve(module, prompt, images, "pixels" if module == "perception" else coords)
    if module == "perception":
        rgb = decode(images[0])
        color = _target_colour(prompt)
        answer = perturb_keypoint(answer, rgb, color, faults, rng)
        size = (rgb.shape[1], rgb.shape[0])
        answer["point_2d"] = list(from_original_point(*answer["point_2d"], coords, size,
                                                      size))
        box = answer["bbox_2d"]
        answer["bbox_2d"] = [*from_original_point(box[0], box[1], coords, size, size),
                             *from_original_point(box[2], box[3], coords, size, size)]
        if rng.random() < faults.other_shape:
            answer = reshaped(answer, rng)
    elif module == "action" and rng.random() < faults.bad_action:
        answer = perturb_action(answer, rng)
    elif module == "goal" and (faults.plan_copies or faults.plan_forgets):
        answer = misread_plan(answer, faults.plan_copies, faults.plan_forgets)
    return wrap_text(module, garble(module, answer, faults, rng), style)
