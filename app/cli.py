"""The `actflex` command: serve the API, run a standalone worker, render and evaluate drawings,
benchmark."""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import threading
from pathlib import Path


def _serve(args: argparse.Namespace) -> None:
    import uvicorn

    from app import logs
    from app.config import Settings
    from app.main import create_app

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port),
                                   ("workers", args.workers)) if v is not None}
    settings = Settings(**overrides)
    _db_upgrade_quietly(settings)
    _check_bind(settings)
    logs.setup(settings.log_format, settings.log_level)
    # log_config=None: uvicorn's own loggers (access lines included) go through app/logs.py.
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port,
                log_level=settings.log_level.lower(), log_config=None)


def _db_upgrade_quietly(settings) -> None:  # type: ignore[no-untyped-def]
    """Bring the store's schema to this release's revision before serving (a no-op when it
    is there already)."""
    from app.store.db import connect
    from app.store.migrate import upgrade_database

    db = connect(settings.database_url, settings.sqlite_busy_timeout_ms)
    try:
        print(f"actflex: store at revision {upgrade_database(db)}", file=sys.stderr)
    finally:
        db.dispose()


def _db(args: argparse.Namespace) -> None:
    """Schema migrations of the configured store (ACTFLEX_DATABASE_URL)."""
    from app.config import Settings
    from app.store.db import connect
    from app.store.migrate import (
        current_revision,
        downgrade_database,
        head,
        made_before_migrations,
        upgrade_database,
    )

    settings = Settings()
    db = connect(settings.database_url, settings.sqlite_busy_timeout_ms)
    try:
        if args.db_command == "upgrade":
            legacy = made_before_migrations(db)
            rev = upgrade_database(db, args.revision)
            note = " (a store of the release before migrations, kept as it was)" if legacy \
                else ""
            print(f"at revision {rev}{note}")
        elif args.db_command == "downgrade":
            downgrade_database(db, args.revision)
            print(f"at revision {current_revision(db) or 'base'}")
        else:
            rev = current_revision(db)
            print(f"{rev or 'none'} (this release: {head()})")
    finally:
        db.dispose()


def _check_bind(settings) -> None:  # type: ignore[no-untyped-def]
    """Exit with the reason before serving an open API on a non-loopback address."""
    from app.store.db import open_database
    from app.store.keys import closed
    from app.trust import check_bind

    db = open_database(settings.database_url, settings.sqlite_busy_timeout_ms)
    try:
        check_bind(settings, has_keys=closed(db))
    finally:
        db.dispose()


def _keys(args: argparse.Namespace) -> None:
    """Create, list, revoke API keys in the configured store, or open it again."""
    import time

    from app.config import Settings
    from app.errors import ActFlexError
    from app.store import keys
    from app.store.db import open_database

    settings = Settings()
    db = open_database(settings.database_url, settings.sqlite_busy_timeout_ms)
    try:
        if args.keys_command == "create":
            key = keys.create_key(db, args.name, args.role)
            print(key)
            print(f"# key {args.name!r} ({args.role}): shown once, only its hash is stored",
                  file=sys.stderr)
        elif args.keys_command == "revoke":
            keys.revoke_key(db, args.name)
            print(f"revoked {args.name}")
            if not any(row.revoked_at is None for row in keys.list_keys(db)):
                print("# no live key is left: the service stays closed to everyone until "
                      "`actflex keys create` or `actflex keys open`", file=sys.stderr)
        elif args.keys_command == "open":
            forgotten = keys.reopen(db)
            print(f"open: no key is needed now ({forgotten} revoked keys forgotten); a "
                  "server bound beyond loopback refuses every request until a key exists")
        else:
            for row in keys.list_keys(db):
                made = time.strftime("%Y-%m-%d %H:%M", time.localtime(row.created_at))
                state = "revoked" if row.revoked_at else "live"
                print(f"{row.name}\t{row.role}\t{row.prefix}...\t{made}\t{state}")
    except ActFlexError as exc:
        raise SystemExit(f"actflex keys: {exc}") from None
    finally:
        db.dispose()


def _worker(args: argparse.Namespace) -> None:
    from app import logs
    from app.config import Settings
    from app.jobs.executor import serve_processes
    from app.jobs.worker import serve_forever

    settings = Settings()
    logs.setup(settings.log_format, settings.log_level)
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    signal.signal(signal.SIGINT, lambda *_: stopping.set())
    if args.concurrency > 1:
        serve_processes(settings, args.concurrency, stopping)
    else:
        serve_forever(settings, stopping)


def _render_cad(args: argparse.Namespace) -> None:
    from app.sim.cad import write_drawing
    from app.sim.products import PRODUCTS

    names = list(PRODUCTS) if args.product == "all" else [args.product]
    for name in names:
        if name not in PRODUCTS:
            raise SystemExit(f"unknown product {name!r}; available: {', '.join(PRODUCTS)}")
        kw = {k: v for k, v in (("view", args.view), ("background", args.background)) if v}
        tags = [re.sub(r"[^A-Za-z0-9]+", "-", v).strip("-") for v in kw.values()]
        stem = "_".join([name, *tags])
        png, truth = write_drawing(PRODUCTS[name], Path(args.out), stem=stem, **kw)
        print(f"wrote {png} and {truth.name}")


def _eval_cad(args: argparse.Namespace) -> None:
    """Score every drawing with ground truth in a folder with the paper's rubric, per model."""
    from app.jobs.cad_eval import evaluate_dir, format_comparison, format_table

    models = args.model or ["symbolic"]
    results = {m: evaluate_dir(args.dir, m) for m in models}
    if not results[models[0]]:
        raise SystemExit(f"no drawing with a ground-truth .json next to it in {args.dir}")
    if len(models) == 1:
        print(format_table(results[models[0]]))
    print(format_comparison(results))


def _train_decoder(args: argparse.Namespace) -> None:
    """Train the segmenter the symbolic decoder finds parts with."""
    from app.llm.symbolic.drawing.learn.train import train

    figures = train(Path(args.out), sheets=args.sheets, steps=args.steps, batch=args.batch,
                    seed=args.seed)
    print(f"wrote {args.out}: {figures['bytes'] / 1e6:.1f} MB, {figures['sheets']} sheets, "
          f"{figures['steps']} steps, final loss {figures['loss']:.4f}, "
          f"{figures['seconds']:.0f} s")


def _demo(args: argparse.Namespace) -> None:
    """Submit the SB demo job to a running server `runs` times and print what happened."""
    import json
    import statistics
    import time

    import httpx

    key = args.key or os.environ.get("ACTFLEX_API_KEY")
    headers = {"Authorization": f"Bearer {key}"} if key else {}
    with httpx.Client(base_url=args.url, timeout=30, headers=headers) as client:
        drawing = client.get(f"/api/scenes/{args.scene}/cad").raise_for_status().content
        walls = []
        for run in range(args.runs):
            start = time.perf_counter()
            response = client.post("/api/jobs", files={"cad_image": ("cad.png", drawing,
                                                                     "image/png")},
                                   data={"task": args.task, "robot": args.robot,
                                         "scene": args.scene, "placement": args.placement})
            if response.status_code != 202:
                raise SystemExit(f"submit failed: {response.status_code} {response.text}")
            job_id = response.json()["id"]
            while (job := client.get(f"/api/jobs/{job_id}").json())["status"] not in (
                    "succeeded", "failed", "cancelled"):
                time.sleep(0.05)
            walls.append(time.perf_counter() - start)
            metrics = (job.get("result") or {}).get("metrics")
            print(f"run {run + 1}: {job['status']} in {walls[-1]:.2f} s wall, "
                  f"{job['sim_time']:.2f} s simulated, metrics {json.dumps(metrics)}"
                  + (f", {job['reason']}: {job['error']}" if job["reason"] else ""))
        print(f"median wall time of {len(walls)}: {statistics.median(walls):.2f} s")


def main(argv: list[str] | None = None) -> None:
    """Parse the command line and run the chosen subcommand."""
    args = build_parser().parse_args(argv)
    args.func(args)


def build_parser() -> argparse.ArgumentParser:
    """Every subcommand, the benchmarks' included."""
    from app.paths import release

    parser = argparse.ArgumentParser(prog="actflex", description=__doc__)
    parser.add_argument("--version", action="version", version=f"actflex {release()}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_service_commands(sub)
    _add_store_commands(sub)
    _add_drawing_commands(sub)
    from app.client import add_client_commands  # the terminal client of a running server

    add_client_commands(sub)
    from app.bench.cli import add_bench_parser  # light: its handlers import lazily

    add_bench_parser(sub)
    return parser


def _add_service_commands(sub: argparse._SubParsersAction) -> None:
    """serve, worker and demo."""
    serve = sub.add_parser("serve", help="run the API (and its workers)")
    serve.add_argument("--host", help="bind address (default ACTFLEX_HOST or 127.0.0.1)")
    serve.add_argument("--port", type=int, help="port (default ACTFLEX_PORT or 8000)")
    serve.add_argument("--workers", type=int, help="worker processes (default ACTFLEX_WORKERS)")
    serve.set_defaults(func=_serve)
    worker = sub.add_parser("worker", help="run standalone workers on this host (any host that "
                            "reaches the store: ACTFLEX_DATABASE_URL)")
    worker.add_argument("--concurrency", type=int, default=1, metavar="N",
                        help="worker processes (each runs one job at a time; default 1)")
    worker.set_defaults(func=_worker)
    demo = sub.add_parser("demo", help="run the demo job against a running server")
    demo.add_argument("--url", default="http://127.0.0.1:8000")
    demo.add_argument("--key", help="API key of a server that has keys (default "
                      "ACTFLEX_API_KEY)")
    demo.add_argument("--runs", type=int, default=1)
    demo.add_argument("--robot", default="panda")
    demo.add_argument("--scene", default="SB")
    demo.add_argument("--task", default="Disassemble the battery pack")
    demo.add_argument("--placement", default='{"x": 0, "y": 0, "z": 0}')
    demo.set_defaults(func=_demo)


def _add_store_commands(sub: argparse._SubParsersAction) -> None:
    """db (migrations) and keys."""
    db = sub.add_parser("db", help="schema migrations of the store (ACTFLEX_DATABASE_URL)")
    db_sub = db.add_subparsers(dest="db_command", required=True)
    up = db_sub.add_parser("upgrade", help="bring the schema to this release (serve does it "
                           "on start); a store of the release before migrations keeps its rows")
    up.add_argument("revision", nargs="?", default="head")
    down = db_sub.add_parser("downgrade", help="take the schema back to a revision (drops "
                             "what came after it)")
    down.add_argument("revision")
    db_sub.add_parser("current", help="the store's revision and this release's")
    db.set_defaults(func=_db)
    keys = sub.add_parser("keys", help="API keys: create (printed once), list, revoke, open")
    keys_sub = keys.add_subparsers(dest="keys_command", required=True)
    create = keys_sub.add_parser("create", help="print a new key; only its hash is stored")
    create.add_argument("name", help="who or what uses it, e.g. alice or sweep-runner")
    create.add_argument("--role", choices=["operator", "admin"], required=True,
                        help="operator: submit and steer jobs, answer prompts; admin: also "
                             "add robots, products and knowledge")
    keys_sub.add_parser("list", help="every key: name, role, prefix, created, state")
    revoke = keys_sub.add_parser("revoke", help="revoke a key at once (revoking the last "
                                 "one leaves the service closed)")
    keys_sub.add_parser("open", help="open the service again once no live key is left "
                        "(forgets the revoked ones)")
    revoke.add_argument("name")
    keys.set_defaults(func=_keys)


def _add_drawing_commands(sub: argparse._SubParsersAction) -> None:
    """render-cad and eval-cad."""
    render = sub.add_parser("render-cad", help="write a product's exploded-view drawing")
    render.add_argument("product", help="product name, or 'all'")
    render.add_argument("--out", default=".", help="output directory")
    render.add_argument("--view", help="isometric (default), front or perspective")
    render.add_argument("--background", help="a colour, or gradient[:top,bottom]")
    render.set_defaults(func=_render_cad)
    evaluate = sub.add_parser("eval-cad", help="score the drawing decoder on a folder of "
                              "drawings with ground-truth JSON (the paper's rubric)")
    evaluate.add_argument("dir", help="folder of X.png/X.jpg + X.json pairs")
    evaluate.add_argument("--model", action="append", help="model id for the goal module "
                          "(repeat to compare models side by side; default symbolic)")
    evaluate.set_defaults(func=_eval_cad)
    train = sub.add_parser("train-decoder", help="train the decoder's part segmenter on "
                           "generated sheets and write it as ONNX (needs the train extra)")
    train.add_argument("--out", default=str(Path(__file__).parent / "llm" / "symbolic" /
                                             "drawing" / "segmenter.onnx"))
    train.add_argument("--sheets", type=int, default=2400, help="generated training sheets")
    train.add_argument("--steps", type=int, default=2200, help="optimiser steps")
    train.add_argument("--batch", type=int, default=12, help="crops per step")
    train.add_argument("--seed", type=int, default=0, help="seed of sheets, weights, batches")
    train.set_defaults(func=_train_decoder)


if __name__ == "__main__":
    main()
