"""The `actflex` command: serve the API, run a standalone worker, render drawings."""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from pathlib import Path


def _serve(args: argparse.Namespace) -> None:
    import uvicorn

    from app.config import Settings
    from app.main import create_app

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port),
                                   ("workers", args.workers)) if v is not None}
    settings = Settings(**overrides)
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port,
                log_level="info")


def _worker(_args: argparse.Namespace) -> None:
    from app.config import Settings
    from app.jobs.worker import serve_forever

    logging.basicConfig(level=logging.INFO, format="%(asctime)s worker %(message)s")
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    signal.signal(signal.SIGINT, lambda *_: stopping.set())
    serve_forever(Settings(), stopping)


def _render_cad(args: argparse.Namespace) -> None:
    from app.sim.cad import write_drawing
    from app.sim.products import PRODUCTS

    names = list(PRODUCTS) if args.product == "all" else [args.product]
    for name in names:
        if name not in PRODUCTS:
            raise SystemExit(f"unknown product {name!r}; available: {', '.join(PRODUCTS)}")
        write_drawing(PRODUCTS[name], Path(args.out))
        print(f"wrote {Path(args.out) / name}.png and .json")


def main(argv: list[str] | None = None) -> None:
    """Parse the command line and run the chosen subcommand."""
    parser = argparse.ArgumentParser(prog="actflex", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    serve = sub.add_parser("serve", help="run the API (and its workers)")
    serve.add_argument("--host", help="bind address (default ACTFLEX_HOST or 127.0.0.1)")
    serve.add_argument("--port", type=int, help="port (default ACTFLEX_PORT or 8000)")
    serve.add_argument("--workers", type=int, help="worker processes (default ACTFLEX_WORKERS)")
    serve.set_defaults(func=_serve)
    worker = sub.add_parser("worker", help="run one standalone worker process")
    worker.set_defaults(func=_worker)
    render = sub.add_parser("render-cad", help="write a product's exploded-view drawing")
    render.add_argument("product", help="product name, or 'all'")
    render.add_argument("--out", default=".", help="output directory")
    render.set_defaults(func=_render_cad)
    args = parser.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
