"""Images as a given model wants them, and its coordinates back in pixels of the original image.

Vision models differ: some report points in pixels of the image they were sent, some normalise
to 0-1000 or 0-1 whatever the size, and many work best (or only) below a maximum side. The
recorder prepares each request's images with `prepare` and maps the answer back with
`Prepared.to_original`, so the pipeline and the world checks only ever see original pixels.
"""

from __future__ import annotations

import base64
import hashlib
from dataclasses import dataclass
from io import BytesIO
from typing import Any

import cv2
import numpy as np
from PIL import Image

from app.llm.base import Coords, ImageInput, ModelOptions

# Answer fields holding image coordinates, and how many (u, v) pairs each holds.
POINT_FIELDS = {"point_2d": 1, "bbox_2d": 2}
SCALE = {"norm1000": 1000.0, "norm1": 1.0}


def media_type(data: bytes) -> str:
    """The media type of encoded image bytes, judged by content."""
    return "image/jpeg" if data.startswith(b"\xff\xd8\xff") else "image/png"


def data_url(image: ImageInput) -> str:
    """The image as a `data:` URL (OpenAI-style `image_url`)."""
    return f"data:{media_type(image.png)};base64,{b64(image)}"


def b64(image: ImageInput) -> str:
    """The image's bytes in base64 (Ollama-style `images`)."""
    return base64.b64encode(image.png).decode("ascii")


def image_size(image: ImageInput) -> tuple[int, int]:
    """(width, height), from the pixels if at hand, else from the header."""
    if image.rgb is not None:
        return int(image.rgb.shape[1]), int(image.rgb.shape[0])
    with Image.open(BytesIO(image.png)) as im:
        return im.size


def pixels(image: ImageInput) -> np.ndarray:
    """The image's RGB pixels, decoding its bytes if the caller did not pass them."""
    if image.rgb is not None:
        return image.rgb
    bgr = cv2.imdecode(np.frombuffer(image.png, np.uint8), cv2.IMREAD_COLOR)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def resized(image: ImageInput, max_side: int) -> ImageInput:
    """A copy whose longer side is `max_side` (area averaging), as PNG; smaller images as is."""
    width, height = image_size(image)
    if max(width, height) <= max_side:
        return image
    rgb = pixels(image)
    scale = max_side / max(width, height)
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    small = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(small, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError("could not encode the resized image")
    png = buf.tobytes()
    return ImageInput(png=png, sha256=hashlib.sha256(png).hexdigest(), rgb=small)


def _factors(coords: Coords, sent: tuple[int, int],
             original: tuple[int, int]) -> tuple[float, float]:
    """Original pixels per unit of the model's convention, along u and v."""
    (sw, sh), (ow, oh) = sent, original
    if coords == "pixels":
        return ow / sw, oh / sh
    return ow / SCALE[coords], oh / SCALE[coords]


def to_original_point(u: float, v: float, coords: Coords, sent: tuple[int, int],
                      original: tuple[int, int]) -> tuple[float, float]:
    """A point in the model's convention -> pixels of the original image."""
    fu, fv = _factors(coords, sent, original)
    return u * fu, v * fv


def from_original_point(u: float, v: float, coords: Coords, sent: tuple[int, int],
                        original: tuple[int, int]) -> tuple[float, float]:
    """The inverse of `to_original_point` (what a model should answer for an original pixel)."""
    fu, fv = _factors(coords, sent, original)
    return u / fu, v / fv


@dataclass
class Prepared:
    """The images to send, a note for the prompt, and the way back to original pixels."""

    images: list[ImageInput]
    note: str = ""
    coords: Coords = "pixels"
    sent_size: tuple[int, int] | None = None
    original_size: tuple[int, int] | None = None

    @property
    def identity(self) -> bool:
        return self.coords == "pixels" and self.sent_size == self.original_size

    def model_point(self, u: float, v: float) -> tuple[float, float]:
        """An original pixel in the model's own convention (for messages back to it)."""
        if self.identity or self.sent_size is None:
            return u, v
        return from_original_point(u, v, self.coords, self.sent_size, self.original_size)

    def sent_point(self, u: float, v: float) -> tuple[float, float]:
        """An original pixel in pixels of the (possibly resized) image that was sent."""
        if self.sent_size is None or self.original_size is None:
            return u, v
        return (u * self.sent_size[0] / self.original_size[0],
                v * self.sent_size[1] / self.original_size[1])

    def extent(self) -> str:
        """The range the model's coordinates run over, in words."""
        if self.coords == "norm1000":
            return "0-1000 on both axes"
        if self.coords == "norm1":
            return "0-1 on both axes"
        if self.sent_size is None:
            return "pixels of the attached image"
        return f"pixels of the attached {self.sent_size[0]}x{self.sent_size[1]} image"

    def to_original(self, data: Any) -> Any:
        """The answer with its point fields in original pixels; anything malformed is left
        alone for schema validation to reject."""
        if self.identity or not isinstance(data, dict) or self.sent_size is None:
            return data
        out = dict(data)
        for key, pairs in POINT_FIELDS.items():
            value = out.get(key)
            if not (isinstance(value, list | tuple) and len(value) == 2 * pairs
                    and all(isinstance(c, int | float) and not isinstance(c, bool)
                            for c in value)):
                continue
            mapped: list[float] = []
            for i in range(pairs):
                mapped.extend(to_original_point(value[2 * i], value[2 * i + 1], self.coords,
                                                self.sent_size, self.original_size))
            out[key] = [round(c, 2) for c in mapped]
        return out


def prepare(images: list[ImageInput], options: ModelOptions, *,
            wants_points: bool) -> Prepared:
    """Resize `images` for the model and say how its coordinates map back.

    Points refer to the first image (perception sends one); `wants_points` says whether the
    answer's schema has point fields, and only then does the prompt get a coordinate note.
    """
    if not images:
        return Prepared(images=images)
    if options.max_side is None and options.coords == "pixels":
        size = image_size(images[0])
        return Prepared(images=images, sent_size=size, original_size=size)
    sent = [resized(i, options.max_side) if options.max_side else i for i in images]
    original_size, sent_size = image_size(images[0]), image_size(sent[0])
    prepared = Prepared(images=sent, coords=options.coords, sent_size=sent_size,
                        original_size=original_size)
    if wants_points:
        prepared.note = _note(options.coords, sent_size, resized=sent_size != original_size)
    return prepared


def _note(coords: Coords, size: tuple[int, int], *, resized: bool) -> str:
    """What the prompt must add so the model answers in the convention we will map back."""
    if coords == "pixels":
        if not resized:
            return ""
        return (f"\n\nNote: the attached image was resized to {size[0]}x{size[1]} pixels; give "
                "point_2d and bbox_2d in pixels of the attached image.")
    top = "1000, 1000" if coords == "norm1000" else "1, 1"
    return (f"\n\nNote: give point_2d and bbox_2d normalised to 0-{top.split(',')[0]} of the "
            f"attached image's width and height ([0, 0] is the top-left corner, [{top}] the "
            "bottom-right), not in pixels.")


MARK_RGB = (255, 0, 255)  # magenta: a colour no part of ours has


def marked(image: ImageInput, point: tuple[float, float]) -> ImageInput:
    """A copy of `image` with a ring and a cross at `point` (pixels of this image).

    The lines are 1 px wide (two rings, for a model to see them): gone after the 3x3 opening
    that colour segmentation applies, so symbolic code reading the copy is not misled.
    """
    out = np.ascontiguousarray(pixels(image).copy())
    u, v = int(round(point[0])), int(round(point[1]))
    radius = max(8, min(out.shape[:2]) // 40)
    for r in (radius, radius + 3):
        cv2.circle(out, (u, v), r, MARK_RGB, 1, cv2.LINE_8)
    cv2.line(out, (u - radius, v), (u + radius, v), MARK_RGB, 1, cv2.LINE_8)
    cv2.line(out, (u, v - radius), (u, v + radius), MARK_RGB, 1, cv2.LINE_8)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(out, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError("could not encode the marked image")
    png = buf.tobytes()
    return ImageInput(png=png, sha256=hashlib.sha256(png).hexdigest(), rgb=out,
                      heights=image.heights)
