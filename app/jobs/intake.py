"""Checks a job submission and queues it; nothing is stored unless every check passes."""

from __future__ import annotations

import io
import re
import struct
import warnings
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from PIL import Image, UnidentifiedImageError
from pydantic import ValidationError

from app.config import Settings
from app.errors import BadInput, Conflict, NotFound, TooLarge, UnsupportedMedia
from app.jobs.options import (
    ModelChoice,
    Placement,
    SceneOptions,
    as_row,
    parse_form_json,
)
from app.llm.registry import Registry
from app.pipeline.loop import MODULES
from app.pipeline.schemas import PipelineOptions
from app.sim.products import PRODUCTS, ProductSpec, validate_product
from app.sim.robot import RobotLibrary, RobotTemplate
from app.store import queries as q
from app.store import robots as stored_robots
from app.store.db import Database
from app.store.tables import TERMINAL_STATES, Job

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
JPEG_MAGIC = b"\xff\xd8\xff"


def check_image(data: bytes, settings: Settings) -> str:
    """The media type of a PNG or JPEG upload, judged by content; raises on anything else.

    The pixel limit is checked on the header before any pixel is decoded, so a decompression
    bomb costs a few bytes of reading, not gigabytes of memory; so is the smallest size a
    drawing can have (smaller is a 422). The file's integrity is checked without decoding its
    pixels (the worker decodes the drawing, once): a PNG's chunk checksums and its compressed
    stream, a JPEG's marker structure up to its end marker. A 40-megapixel drawing thus costs
    the API process no more memory than its bytes.
    """
    min_side = 32  # px; the decoder itself needs 64 (goal.MIN_SIDE) and says so if it gets less
    if len(data) > settings.max_upload_bytes:
        raise TooLarge(f"upload is {len(data)} bytes; the limit is {settings.max_upload_bytes}")
    if data.startswith(PNG_MAGIC):
        media_type, fmt = "image/png", "PNG"
    elif data.startswith(JPEG_MAGIC):
        media_type, fmt = "image/jpeg", "JPEG"
    else:
        raise UnsupportedMedia("cad_image must be a PNG or JPEG image (judged by its content)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            image = Image.open(io.BytesIO(data), formats=[fmt])
            width, height = image.size
            if width * height > settings.max_image_pixels:
                raise TooLarge(f"image is {width}x{height} = {width * height} pixels; "
                               f"the limit is {settings.max_image_pixels}")
            if min(width, height) < min_side:
                # Too small to show parts at all (a 1x1 pixel, an icon): the uploader's fault.
                raise BadInput(f"image is {width}x{height} px, too small to be a drawing; "
                               f"it needs at least {min_side} px on each side")
            if fmt == "PNG":
                image.verify()  # every chunk's CRC, up to IEND, without decompressing
                _check_png_stream(data)
            else:
                _check_jpeg_markers(data)
    except (Image.DecompressionBombError, Image.DecompressionBombWarning) as exc:
        raise TooLarge(f"image has too many pixels: {exc}") from exc
    except UnidentifiedImageError:
        raise UnsupportedMedia(f"cad_image is not a readable {fmt}: its header is broken") \
            from None
    except (OSError, SyntaxError, ValueError, struct.error, zlib.error) as exc:
        raise UnsupportedMedia(f"cad_image is not a readable {fmt}: {exc}") from exc
    return media_type


# Bytes per pixel sample group by PNG colour type: grey, RGB, palette, grey+alpha, RGBA.
PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
# Adam7 interlacing: each pass's first column and row and its steps.
ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2),
         (0, 1, 1, 2))


def _png_chunks(data: bytes) -> Iterator[tuple[bytes, memoryview]]:
    """(type, payload) of each chunk; PIL's verify() has checked their lengths and CRCs."""
    view, pos = memoryview(data), len(PNG_MAGIC)
    while pos + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        yield kind, view[pos + 8:pos + 8 + length]
        if kind == b"IEND":
            return
        pos += 12 + length


def _check_png_stream(data: bytes) -> None:
    """Inflate the image data without keeping it and check that it is exactly as long as the
    header says: a broken or short stream is refused here, not found by the worker later."""
    chunks = _png_chunks(data)
    kind, header = next(chunks)
    if kind != b"IHDR" or len(header) != 13:
        raise ValueError("the first chunk is not a valid IHDR")
    width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", header)
    bits = PNG_CHANNELS.get(colour, 0) * depth
    if not bits:
        raise ValueError(f"unknown colour type {colour}")
    passes = ADAM7 if interlace else ((0, 0, 1, 1),)
    expected = 0
    for x0, y0, dx, dy in passes:
        cols, rows = -(-(width - x0) // dx), -(-(height - y0) // dy)
        if cols > 0 and rows > 0:
            expected += rows * (1 + -(-cols * bits // 8))  # a filter byte starts each row
    inflate, produced = zlib.decompressobj(), 0
    for kind, payload in chunks:
        if kind != b"IDAT":
            continue
        # 64 KiB in, at most 1 MiB out at a time: memory stays flat however large the image.
        for start in range(0, len(payload), 1 << 16):
            pending = payload[start:start + (1 << 16)]
            while pending and not inflate.eof:
                produced += len(inflate.decompress(pending, 1 << 20))
                pending = inflate.unconsumed_tail
                if produced > expected:
                    raise ValueError("the image data is longer than the header says")
    produced += len(inflate.flush())
    if not inflate.eof or produced != expected:
        raise ValueError(f"the image data is truncated or corrupt ({produced} of {expected} "
                         "bytes)")


# JPEG markers without a length field: TEM, RST0-7, SOI, EOI.
JPEG_STANDALONE = {0x01, *range(0xD0, 0xD8), 0xD8, 0xD9}
# In entropy-coded data a marker is 0xFF followed by anything but 0x00 (a stuffed byte),
# 0xFF (fill) or a restart marker.
JPEG_SCAN_END = re.compile(rb"\xff[^\x00\xff\xd0-\xd7]")


def _check_jpeg_markers(data: bytes) -> None:
    """Walk the JPEG's segments and scans up to the end-of-image marker, without decoding:
    a file cut short or with a broken segment is refused."""
    pos, frame = 2, False  # after SOI
    while True:
        if pos + 2 > len(data) or data[pos] != 0xFF:
            raise ValueError("the file ends before its end-of-image marker (truncated?)"
                             if pos + 2 > len(data) else f"no marker at byte {pos}")
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte before a marker
            pos += 1
            continue
        if marker == 0xD9:  # EOI
            if not frame:
                raise ValueError("the image has no frame header")
            return
        if marker in JPEG_STANDALONE:
            pos += 2
            continue
        if pos + 4 > len(data):
            raise ValueError("the file ends inside a segment header (truncated?)")
        (length,) = struct.unpack(">H", data[pos + 2:pos + 4])
        if length < 2 or pos + 2 + length > len(data):
            raise ValueError("a segment runs past the end of the file (truncated?)")
        frame |= marker in (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD,
                            0xCE, 0xCF)  # SOFn
        pos += 2 + length
        if marker == 0xDA:  # SOS: the entropy-coded data runs to the next real marker
            if not frame:
                raise ValueError("a scan comes before the frame header")
            end = JPEG_SCAN_END.search(data, pos)
            if end is None:
                raise ValueError("the file ends inside the image data (truncated?)")
            pos = end.start()


def robot_library(settings: Settings, db: Database | None) -> RobotLibrary:
    """The robots a process of these settings may run: the uploads in `db` (any host's), the
    template files of the robot directory, then robot_templates/."""
    source = None if db is None else (
        lambda name: stored_robots.stored_templates(db, name=name))
    return RobotLibrary(Path(settings.robot_dir) if settings.robot_dir else None, source)


def scene_names(db: Database) -> list[str]:
    """The built-in products and the uploaded ones."""
    return [*PRODUCTS, *(n for n in q.product_specs(db) if n not in PRODUCTS)]


def find_product(db: Database, name: str) -> ProductSpec:
    """A built-in or uploaded product by name; NotFound lists the valid names."""
    if name in PRODUCTS:
        return PRODUCTS[name]
    spec = q.product_spec(db, name)
    if spec is None:
        raise NotFound(f"unknown scene {name!r}; available: {', '.join(scene_names(db))}")
    return ProductSpec(**spec)


def add_product(db: Database, raw: dict[str, Any]) -> ProductSpec:
    """Validate an uploaded product spec (schema, parts fit, nothing floats) and store it."""
    try:
        spec = ProductSpec(**raw)
    except (TypeError, ValidationError) as exc:
        raise BadInput(f"not a product spec: {exc}") from exc
    if not re.fullmatch(r"[A-Za-z0-9_-]{1,40}", spec.name):
        raise BadInput("name must be 1-40 letters, digits, '_' or '-'")
    if spec.name in PRODUCTS:
        raise Conflict(f"{spec.name!r} is a built-in product")
    if len(spec.parts) > 40:
        raise BadInput("a product has at most 40 parts")
    try:
        validate_product(spec)
    except ValueError as exc:
        raise BadInput(str(exc)) from exc
    q.save_product(db, spec.name, spec.model_dump(mode="json"))
    return spec


def parse_scene_options(raw: str | None) -> dict[str, Any] | None:
    """scene_options (see `app.jobs.options.SceneOptions`) as a job row stores it."""
    return as_row(parse_form_json(raw, "scene_options", SceneOptions))


def check_missing(options: SceneOptions | None, product: ProductSpec) -> None:
    """Refuse a part name in scene_options (missing, cover, no_seal) that matches no removable
    part of the product: it would be ignored, and the job would run as if it were not set."""
    if options is None:
        return
    removable = [p for p in product.parts if p.rests_on]
    valid = sorted({k for p in removable for k in (p.id, p.name, p.type)})
    known = {k.lower() for k in valid}
    named = {"missing": options.missing or [],
             "cover.part": [options.cover.part] if options.cover else [],
             "no_seal.part": [options.no_seal.part] if options.no_seal else []}
    for field_name, names in named.items():
        unknown = [m for m in names if m.strip().lower() not in known]
        if unknown:
            raise BadInput(f"scene_options.{field_name} names no removable part of "
                           f"{product.name}: {', '.join(unknown)}; valid names: "
                           f"{', '.join(valid)}")


def parse_models(raw: str | dict | None, settings: Settings, registry: Registry,
                 base: dict[str, str] | None = None) -> dict[str, str]:
    """The model id per module: given ones checked, the rest from `base` or the server default.

    A `"default"` key sets every module the request does not name.
    """
    given = as_row(parse_form_json(raw, "models", ModelChoice)) or {}
    rest = base or {m: settings.default_models.get(m, settings.default_model) for m in MODULES}
    if "default" in given:
        rest = dict.fromkeys(MODULES, given["default"].strip())
    models = {m: given[m].strip() if m in given else rest[m] for m in MODULES}
    for model_id in set(models.values()):
        registry.resolve(model_id)
    return models


MAX_TASK_CHARS = 2_000


def submit_job(db: Database, settings: Settings, registry: Registry, *, data: bytes, task: str,
               robot: str, scene: str, placement: str | None, models: str | None,
               scene_options: str | None = None, pipeline: str | None = None,
               submitted_by: str | None = None, outside_envelope: str = "refuse") -> Job:
    """Validate everything, then store the drawing and the queued job in one transaction
    (unless the queue is full: QueueFull). A placement outside the envelope the robot proved
    is refused, or with `outside_envelope` "accept" queued with a warning that says so."""
    task = task.strip()
    if not task:
        raise BadInput("task must not be empty")
    if len(task) > MAX_TASK_CHARS:
        raise BadInput(f"task is {len(task)} characters; a task is one sentence of at most "
                       f"{MAX_TASK_CHARS}")
    library = robot_library(settings, db)
    robots = [t.name for t in library.templates()]
    if robot not in robots:
        raise BadInput(f"unknown robot {robot!r}; available: {', '.join(robots)}")
    try:
        product = find_product(db, scene)
    except NotFound as exc:
        raise BadInput(str(exc)) from exc
    where = parse_form_json(placement, "placement", Placement) or Placement()
    warnings = check_envelope(library.load(robot), scene, where.model_dump(),
                              accept_outside=outside_envelope == "accept")
    options = parse_form_json(scene_options, "scene_options", SceneOptions)
    check_missing(options, product)
    chosen = parse_models(models, settings, registry)
    layout = parse_form_json(pipeline, "pipeline", PipelineOptions)
    media_type = check_image(data, settings)
    return q.create_job(db, cad_bytes=data, media_type=media_type, task=task, robot=robot,
                        scene=scene, placement=where.model_dump(), models=chosen,
                        scene_options=as_row(options), pipeline=as_row(layout),
                        submitted_by=submitted_by, admission=admission(settings),
                        warnings=warnings)



def check_envelope(template: RobotTemplate, scene: str, placement: dict[str, float], *,
                   accept_outside: bool = False) -> list[str]:
    """Refuse a job the robot did not prove: a product it is not offered or a placement
    outside its envelope (an uploaded robot's are those of its dry run; a template file's
    those it declares; a template that declares neither is held to none). With
    `accept_outside`, a placement outside is not refused: the warning the job then carries."""
    if template.products is not None and scene not in template.products:
        raise BadInput(f"robot {template.name!r} proved its dry run on "
                       f"{', '.join(template.products)}, not on {scene}: choose one of those, "
                       "or upload the robot again with products that include it")
    if template.envelope is None:
        return []
    outside = template.envelope.outside(placement)
    if not outside:
        return []
    env = template.envelope
    what = (f"{'; '.join(outside)} (placement offsets in the world frame, m and rad; the "
            f"envelope is x {env.x[0]:g}..{env.x[1]:g}, y {env.y[0]:g}..{env.y[1]:g}, z "
            f"{env.z[0]:g}..{env.z[1]:g}, yaw {env.yaw[0]:g}..{env.yaw[1]:g})")
    if accept_outside:
        return [f"the placement is outside the envelope robot {template.name!r} proved at its "
                f"dry run, accepted as asked (outside_envelope=accept): {what}; its dry run "
                "never picked there, so a step may fail"]
    raise BadInput(f"the placement is outside the envelope robot {template.name!r} proved at "
                   f"its dry run: {what}: choose a placement inside it, send "
                   "outside_envelope=accept to run it anyway with a warning, or upload the "
                   "robot again with a wider envelope its dry run passes")


def admission(settings: Settings) -> q.Admission:
    """The queue limits a new job must fit in."""
    return q.Admission(max_queued=settings.max_queued_jobs,
                       max_per_key=settings.max_jobs_per_key)


def rerun_job(db: Database, settings: Settings, registry: Registry, job_id: str,
              models: dict[str, str] | None = None, submitted_by: str | None = None) -> Job:
    """A new job with the same inputs, every module replaying `job_id`'s answers except those
    `models` swaps; 409 until the job has ended (its trace is still growing)."""
    source = q.get_job(db, job_id)
    if source.status not in TERMINAL_STATES:
        raise Conflict(f"job {job_id} is {source.status}; re-run it once it has ended")
    replay = dict.fromkeys(MODULES, f"replay:{job_id}")
    chosen = parse_models(models, settings, registry, base=replay)
    cad = q.get_blob(db, source.cad_sha256)
    return q.create_job(db, cad_bytes=cad.data, media_type=cad.media_type, task=source.task,
                        robot=source.robot, scene=source.scene,
                        placement=source.placement or {}, models=chosen,
                        scene_options=source.scene_options, pipeline=source.pipeline,
                        origin={"rerun_of": job_id}, submitted_by=submitted_by,
                        admission=admission(settings), warnings=source.warnings)
