"""How much one, and four concurrent, 40-megapixel drawing uploads grow the API process's peak
memory (VmHWM). Not a test: run `.venv/bin/python tests/rss_upload.py [png|jpeg]`.

Each scenario gets a fresh server (no workers, no 3D view), warmed up with one small upload so
that imports and the store are in place; the figure is the growth of the server's peak RSS.
"""

from __future__ import annotations

import io
import sys
import tempfile
import threading
from pathlib import Path

import httpx
from PIL import Image, ImageDraw

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conftest import start_server  # noqa: E402

SIZE = (7744, 5164)  # 39.99 megapixels, just under the default 40 MP limit


def drawing(fmt: str) -> bytes:
    """A large line drawing (boxes and leader lines): compresses like a real exploded view."""
    image = Image.new("RGB", SIZE, "white")
    pen = ImageDraw.Draw(image)
    for i in range(60):
        x, y = (i * 997) % (SIZE[0] - 900), (i * 613) % (SIZE[1] - 700)
        pen.rectangle((x, y, x + 800, y + 600), outline=(30, 30, 30), width=6,
                      fill=((i * 40) % 255, 120, 200 - i * 3))
        pen.line((x, y, SIZE[0] - x, SIZE[1] - y), fill=(0, 0, 0), width=3)
    out = io.BytesIO()
    image.save(out, format=fmt, **({"quality": 90} if fmt == "JPEG" else {}))
    return out.getvalue()


def small(fmt: str) -> bytes:
    out = io.BytesIO()
    Image.new("RGB", (320, 240), "white").save(out, format=fmt)
    return out.getvalue()


def kib(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


def post(server, data: bytes, fmt: str, status: list[int]) -> None:
    media = "image/png" if fmt == "PNG" else "image/jpeg"
    with httpx.Client(base_url=server.url, timeout=300) as c:
        r = c.post("/api/jobs", data={"task": "Disassemble the battery pack"},
                   files={"cad_image": (f"d.{fmt.lower()}", data, media)})
    status.append(r.status_code)


def scenario(fmt: str, data: bytes, uploads: int) -> tuple[int, list[int]]:
    """Peak RSS growth in MiB of a fresh server taking `uploads` concurrent uploads."""
    with tempfile.TemporaryDirectory() as base:
        server = start_server(Path(base), ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0")
        try:
            post(server, small(fmt), fmt, [])  # warm-up: imports, store, first request
            pid = server.proc.pid
            before = kib(pid, "VmHWM")
            status: list[int] = []
            threads = [threading.Thread(target=post, args=(server, data, fmt, status))
                       for _ in range(uploads)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            return (kib(pid, "VmHWM") - before) // 1024, status
        finally:
            server.stop()


def main() -> None:
    fmt = (sys.argv[1] if len(sys.argv) > 1 else "png").upper()
    fmt = "JPEG" if fmt in ("JPG", "JPEG") else "PNG"
    data = drawing(fmt)
    print(f"{fmt} {SIZE[0]}x{SIZE[1]} ({SIZE[0] * SIZE[1] / 1e6:.1f} MP), "
          f"{len(data) / 2**20:.1f} MiB")
    for uploads in (1, 4):
        growth, status = scenario(fmt, data, uploads)
        print(f"{uploads} upload(s): peak RSS +{growth} MiB (statuses {sorted(status)})")


if __name__ == "__main__":
    main()
