"""Bad input through the real API: the right status, and no job, blob or file left behind."""

from __future__ import annotations

import io
import sqlite3
import struct
import zlib

import numpy as np
import pytest
from PIL import Image, ImageFile

from app.config import Settings
from app.errors import UnsupportedMedia
from app.jobs.intake import check_image


def png_header_only(width: int, height: int) -> bytes:
    """A tiny PNG whose header claims a huge image (a decompression bomb's opening)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(b"\x00" * 64)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def image_bytes(fmt: str, size=(64, 48)) -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", size, (200, 100, 50)).save(buf, format=fmt)
    return buf.getvalue()


def noisy(fmt: str, size=(160, 120)) -> bytes:
    """An image whose pixel data is most of the file, so a cut lands inside it."""
    pixels = np.random.default_rng(7).integers(0, 256, (size[1], size[0], 3), dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(pixels).save(buf, format=fmt)
    return buf.getvalue()


def cut(data: bytes, at: float) -> bytes:
    """The first `at` of `data`, as an interrupted upload or copy leaves it."""
    return data[:int(len(data) * at)]


def flipped(data: bytes, at: float) -> bytes:
    """`data` with one byte inverted at this fraction of its length."""
    out = bytearray(data)
    out[int(len(out) * at)] ^= 0xFF
    return bytes(out)


def png_with_short_stream() -> bytes:
    """A PNG whose checksums are all right but whose image data stops 10 rows early."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    rows = b"".join(b"\x00" + bytes([y]) * 64 * 3 for y in range(38))  # 38 of 48 rows
    ihdr = struct.pack(">IIBBBBB", 64, 48, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows))
            + chunk(b"IEND", b""))


@pytest.fixture(scope="module")
def server(server_factory):
    # No workers: these tests are about intake; 1 MiB upload and 4 MP limits keep them fast.
    return server_factory(ACTFLEX_WORKERS="0", ACTFLEX_MAX_UPLOAD_BYTES=str(1024 * 1024),
                          ACTFLEX_MAX_IMAGE_PIXELS="4000000")


def counts(server) -> dict[str, int]:
    con = sqlite3.connect(server.db_path)
    try:
        return {t: con.execute(f"select count(*) from {t}").fetchone()[0]
                for t in ("job", "blob", "step", "event", "modelcall")}
    finally:
        con.close()


def submit(server, data: bytes, filename="drawing.png", content_type="image/png", **form):
    fields = {"task": "Disassemble the battery pack", "robot": "panda", "scene": "SB", **form}
    fields = {k: v for k, v in fields.items() if v is not None}
    with server.client() as c:
        return c.post("/api/jobs", data=fields,
                      files={"cad_image": (filename, data, content_type)})


CASES = [
    ("oversized body", dict(data=b"\x89PNG\r\n\x1a\n" + b"\0" * (2 * 1024 * 1024)), 413, "exceeds"),
    ("text named .png", dict(data=b"hello, not an image at all"), 415, "PNG or JPEG"),
    ("GIF", dict(data=image_bytes("GIF"), filename="x.gif", content_type="image/gif"), 415,
     "PNG or JPEG"),
    ("truncated PNG", dict(data=image_bytes("PNG")[:60]), 415, "not a readable"),
    # Broken files are refused at upload, without decoding their pixels, not by a failed job.
    ("PNG cut inside its image data", dict(data=cut(noisy("PNG"), 0.6)), 415, "not a readable"),
    ("PNG without IEND", dict(data=noisy("PNG")[:-12]), 415, "not a readable"),
    ("PNG with a flipped byte", dict(data=flipped(noisy("PNG"), 0.6)), 415, "checksum"),
    ("PNG stream short, checksums right", dict(data=png_with_short_stream()), 415,
     "truncated or corrupt"),
    ("JPEG cut inside its image data",
     dict(data=cut(noisy("JPEG"), 0.6), content_type="image/jpeg"), 415, "truncated"),
    ("JPEG without EOI", dict(data=noisy("JPEG")[:-2], content_type="image/jpeg"), 415,
     "truncated"),
    ("JPEG cut in its headers", dict(data=noisy("JPEG")[:200], content_type="image/jpeg"), 415,
     "not a readable"),
    ("bomb header", dict(data=png_header_only(30000, 30000)), 413, "pixels"),
    ("over pixel cap", dict(data=png_header_only(2500, 2000)), 413, "limit"),
    ("unknown robot", dict(data=image_bytes("PNG"), robot="r2d2"), 422, "panda"),
    ("unknown scene", dict(data=image_bytes("PNG"), scene="XYZ"), 422, "SB"),
    ("missing task", dict(data=image_bytes("PNG"), task=None), 422, "task"),
    ("blank task", dict(data=image_bytes("PNG"), task="   "), 422, "task"),
    ("placement not JSON", dict(data=image_bytes("PNG"), placement="{x:1"), 422, "placement"),
    ("placement off the table", dict(data=image_bytes("PNG"), placement='{"x": 5}'), 422,
     "placement"),
    ("unknown model provider", dict(data=image_bytes("PNG"), models='{"goal": "nope:x"}'), 422,
     "nope"),
    ("unknown module", dict(data=image_bytes("PNG"), models='{"wings": "symbolic"}'), 422,
     "wings"),
]


@pytest.mark.parametrize("name,kwargs,status,needle", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused_and_leaves_nothing(server, name, kwargs, status, needle):
    before = counts(server)
    response = submit(server, **kwargs)
    assert response.status_code == status, response.text
    assert needle.lower() in response.text.lower()
    assert counts(server) == before
    assert list(server.tmp_dir.iterdir()) == []  # no spooled upload left on disk


def test_a_form_field_that_is_not_utf8_is_refused(server):
    before = counts(server)
    with server.client() as c:
        response = c.post("/api/jobs", files={
            "cad_image": ("a.png", image_bytes("PNG"), "image/png"),
            # no file name: a form field, its last two bytes not UTF-8
            "task": (None, b"Disassemble the pack\xff\xfe")})
    assert response.status_code == 400, response.text
    assert counts(server) == before


def test_the_openapi_document_says_what_a_request_needs_now(server):
    with server.client() as c:
        spec = c.get("/openapi.json").json()
    operations = [op for ops in spec["paths"].values() for op in ops.values()]
    assert not any("security" in op for op in operations)  # open: no key asked for
    stream = spec["paths"]["/api/jobs/{job_id}/events"]["get"]["responses"]["200"]["content"]
    assert stream["text/event-stream"]["schema"]["contentMediaType"] == "text/event-stream"


def test_chunked_oversized_body_is_cut_off(server):
    def body():  # a well-formed multipart upload that just keeps going, without Content-Length
        yield (b'--x\r\nContent-Disposition: form-data; name="cad_image"; filename="a.png"\r\n'
               b"Content-Type: image/png\r\n\r\n\x89PNG\r\n\x1a\n")
        for _ in range(40):
            yield b"\0" * 65536
    with server.client() as c:
        response = c.post("/api/jobs", content=body(),
                          headers={"content-type": "multipart/form-data; boundary=x"})
    assert response.status_code == 413
    assert counts(server)["blob"] == 0
    assert list(server.tmp_dir.iterdir()) == []


def test_valid_jpeg_is_accepted_and_queued(server):
    response = submit(server, image_bytes("JPEG"), filename="d.jpg", content_type="image/jpeg")
    assert response.status_code == 202, response.text
    body = response.json()
    assert body["status"] == "queued"
    with server.client() as c:
        job = c.get(f"/api/jobs/{body['id']}").json()
        assert job["models"] == {m: "symbolic" for m in
                                 ("goal", "entity", "perception", "matching", "action")}
        assert c.get(f"/api/blobs/{job['cad_sha256']}").headers["content-type"] == "image/jpeg"
        assert c.post(f"/api/jobs/{body['id']}/cancel").json()["status"] == "cancelled"
        assert c.post(f"/api/jobs/{body['id']}/cancel").status_code == 409


def test_unknown_ids_are_404(server):
    with server.client() as c:
        assert c.get("/api/jobs/nope").status_code == 404
        assert c.get("/api/traces/999999").status_code == 404
        assert c.get("/api/blobs/" + "0" * 64).status_code == 404
        assert c.get("/api/scenes/NOPE/cad").status_code == 404


@pytest.mark.parametrize("fmt", ["PNG", "JPEG"])
def test_a_valid_image_is_checked_without_decoding_its_pixels(monkeypatch, fmt):
    """The API process only reads headers and structure: Pillow's pixel decoder never runs."""
    data = image_bytes(fmt, size=(2000, 1500))

    def no_decoding(self):
        raise AssertionError("check_image decoded the pixels")

    monkeypatch.setattr(ImageFile.ImageFile, "load", no_decoding)
    settings = Settings(workers=0)
    assert check_image(data, settings) == f"image/{fmt.lower()}"
    with pytest.raises(UnsupportedMedia):  # and the same path still refuses a cut file
        check_image(cut(noisy(fmt), 0.5), settings)
