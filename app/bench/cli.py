"""The `actflex bench` subcommands: `grid`, `service`, `noisy`, `fake-server`, `stops`,
`stop-trouble`, `decode-bombs`, `fuzz`, `example-arms`, `reconcile`, `access`, `store`,
`memory`, `rehearsal`, `features` and `push`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from app.bench.cli_ops import add_ops_parsers
from app.bench.cli_trust import add_trust_parsers, split_names
from app.bench.toolkit import add_toolkit_parser
from app.bench.waits import add_waits_parser


def _grid(args: argparse.Namespace) -> None:
    from app.bench.grid import GridSpec, parse_placements, run_grid
    from app.errors import ActFlexError

    spec = GridSpec(robots=split_names(args.robots), products=split_names(args.products),
                    placements=parse_placements(args.placements, args.seed),
                    out=Path(args.out), models=args.models, workers=args.workers,
                    on_prompt=args.on_prompt, report_only=args.report_only,
                    realism=args.realism, seed=args.seed)
    try:
        report = run_grid(spec)
    except ActFlexError as exc:
        raise SystemExit(f"bench grid: {exc}") from exc
    ok = sum(int(r["success"]) for r in report.rows)
    print(f"{len(report.rows)} runs ({report.submitted} new, {report.skipped} already "
          f"finished), {ok} went through, {report.wall_s:.1f} s wall", file=sys.stderr)
    if report.peak_rss_mb:
        print("peak RSS per worker: " + ", ".join(f"{mb:.0f} MiB"
                                                  for mb in report.peak_rss_mb.values()),
              file=sys.stderr)
    plots = ("grid.png" if len(spec.levels) == 1
             else ", ".join(f"grid-{level}.png" for level in spec.levels))
    print(f"wrote runs.csv, tables.md and {plots} in {spec.out}")


def _levels(text: str) -> str:
    """A comma-separated list of realism levels, checked against the levels table."""
    from app.sim.realism import LEVELS

    levels = [v.strip() for v in text.split(",") if v.strip()]
    unknown = [v for v in levels if v not in LEVELS]
    if not levels or unknown:
        raise argparse.ArgumentTypeError(f"realism levels are {', '.join(LEVELS)}; "
                                         f"got {text!r}")
    return ",".join(levels)


def _service(args: argparse.Namespace) -> None:
    from app.bench.service import ServiceSpec, format_report, run_service_bench

    spec = ServiceSpec(url=args.url, jobs=args.jobs, concurrency=args.concurrency,
                       start=args.start, workers=args.workers, robot=args.robot,
                       scene=args.scene, placement=args.placement, models=args.models,
                       sample_s=args.sample_s)
    report = run_service_bench(spec)
    print(format_report(report))
    if args.json:
        import json

        Path(args.json).write_text(json.dumps(report, indent=2))


def _noisy(args: argparse.Namespace) -> None:
    from dataclasses import replace

    from app.bench.grid import parse_placements
    from app.bench.noisy import NOISY, NoisySpec, format_summary, run_noisy, summarise

    faults = replace(NOISY, **json.loads(args.faults)) if args.faults else NOISY
    spec = NoisySpec(products=split_names(args.products), robot=args.robot,
                     placements=parse_placements(args.placements, args.seed),
                     layouts=split_names(args.layouts), faults=faults, out=Path(args.out))
    rows = run_noisy(spec)
    summary = summarise(rows)
    text = format_summary(summary, faults)
    print(text)
    (spec.out / "noisy_summary.txt").write_text(text + "\n")
    (spec.out / "noisy_summary.json").write_text(json.dumps(summary, indent=2))


def _fake_server(args: argparse.Namespace) -> None:
    import time

    from app.bench.fake_models import FakeModelServer, Faults

    faults = Faults(**json.loads(args.faults)) if args.faults else None
    server = FakeModelServer(args.protocol, coords=args.coords, faults=faults,
                             port=args.port).start()
    print(f"fake {args.protocol} model server at {server.url} (faults: {faults})", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        server.stop()


def _stops(args: argparse.Namespace) -> None:
    from app.bench.stops import StopsSpec, run_stops

    spec = StopsSpec(stops=args.stops, paces=tuple(float(p) for p in split_names(args.paces)),
                     seed=args.seed, budget_s=args.budget_s, out=Path(args.out),
                     worker_nice=args.worker_nice,
                     store=Path(args.store) if args.store else None)
    _, summary = run_stops(spec)
    print("\n".join(summary))
    print(f"wrote {spec.out / 'stops.csv'} and {spec.out / 'summary.md'}")


def _access(args: argparse.Namespace) -> None:
    from app.bench.access import AccessSpec, run_access_bench, write_report

    spec = AccessSpec(burst=args.burst, concurrency=args.concurrency,
                      max_queued=args.max_queued, per_key=args.per_key, out=Path(args.out))
    rows = run_access_bench(spec)
    for row in rows:
        print(f"{row['figure']}: {row['value']} {row['unit']}")
    print(f"wrote {write_report(rows, spec.out)}")


def _add_scene_arguments(parser: argparse.ArgumentParser, products: str) -> None:
    """--products, --placements and --seed, as grid and noisy take them."""
    parser.add_argument("--products", default=products)
    parser.add_argument("--placements", default="paper",
                        help="paper (the 18), random:N, or a JSON list of {x, y, z}")
    parser.add_argument("--seed", type=int, default=0, help="seed for random:N")


def _store(args: argparse.Namespace) -> None:
    from app.bench.store import run_store_bench

    backends = ["sqlite", "postgresql"] if args.backend == "both" else [args.backend]
    results = run_store_bench(backends, args.scenarios.split(","), args.url,
                              args.claim_workers, args.claims, args.writers, args.seconds,
                              args.chaos_jobs, args.chaos_workers,
                              ["--robots", args.robots, "--products", args.products,
                               "--placements", args.placements], args.rounds)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))


def _memory(args: argparse.Namespace) -> None:
    from app.bench.episodic import MemorySpec, format_table, run_memory_bench

    spec = MemorySpec(product=args.product, part=args.part, radius=args.radius, jobs=args.jobs,
                      robot=args.robot, out=Path(args.out))
    print(format_table(run_memory_bench(spec)))
    print(f"wrote memory.csv in {spec.out}", file=sys.stderr)


def _worker_memory(args: argparse.Namespace) -> None:
    from app.bench.worker_memory import run, summary

    print(summary(run(args.jobs, args.realism, args.product, Path(args.out))))


def _rehearsal(args: argparse.Namespace) -> None:
    from app.bench.grid import parse_placements
    from app.bench.rehearsal import RehearsalSpec, format_table, run_rehearsal_bench

    spec = RehearsalSpec(products=args.products.split(","),
                         placements=parse_placements(args.placements), robot=args.robot,
                         order=args.order, out=Path(args.out), cover=args.cover)
    rows = run_rehearsal_bench(spec)
    if spec.cover:
        print(f"every job with scene_options.cover on {spec.cover!r} (what lies under it is "
              "hidden from the camera)")
    print(format_table(rows))
    print(f"wrote rehearsal.csv in {spec.out}", file=sys.stderr)


def _features(args: argparse.Namespace) -> None:
    from app.bench.features import FeaturesSpec, format_table, run_features_bench
    from app.bench.grid import parse_placements

    spec = FeaturesSpec(products=args.products.split(","),
                        placements=parse_placements(args.placements), robot=args.robot,
                        orders=["right", "wrong"] if args.order == "both" else [args.order],
                        realism=args.realism, out=Path(args.out))
    print(format_table(run_features_bench(spec)))
    print(f"wrote features.csv in {spec.out}", file=sys.stderr)


def add_bench_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `bench` subcommands on the top-level subparsers."""
    bench = sub.add_parser("bench", help="benchmarks: the evaluation grid, the service")
    kinds = bench.add_subparsers(dest="bench", required=True)
    _grid_parser(kinds)
    _noisy_parser(kinds)
    _fake_server_parser(kinds)
    _service_parser(kinds)
    _stops_parser(kinds)
    add_trust_parsers(kinds)
    _access_parser(kinds)
    _store_parser(kinds)
    _memory_parser(kinds)
    _worker_memory_parser(kinds)
    _rehearsal_parser(kinds)
    _features_parser(kinds)
    add_waits_parser(kinds)
    add_toolkit_parser(kinds)
    add_ops_parsers(kinds)


def _grid_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench grid`."""
    grid = kinds.add_parser("grid", help="run robots x products x placements as jobs and "
                            "write runs.csv, tables.md and grid.png")
    grid.add_argument("--robots", default="panda,ur10,kuka_iiwa")
    _add_scene_arguments(grid, "SB,DB,SBDS,DBDS,FB")
    grid.add_argument("--models", help='JSON {module: model id}, e.g. {"goal": "symbolic"}')
    grid.add_argument("--workers", type=int, default=2, help="worker processes")
    grid.add_argument("--on-prompt", choices=("skip", "fail"), default="skip",
                      help="what a question to the (absent) human does to its job")
    grid.add_argument("--out", default="bench-grid", help="run directory (resumable)")
    grid.add_argument("--report-only", action="store_true",
                      help="rewrite the outputs from the runs finished so far; run nothing")
    grid.add_argument("--realism", type=_levels, metavar="LEVEL[,LEVEL...]",
                      help="randomised cell of every job (scene_options.realism: none, mild, "
                      "realistic, harsh); its seeds derive from --seed and the combination; "
                      "several levels alternate job by job and are reported side by side")
    grid.set_defaults(func=_grid)


def _noisy_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench noisy`."""
    noisy = kinds.add_parser("noisy", help="whole jobs against a perfect and an imperfect "
                             "fake model server, per call layout")
    noisy.add_argument("--robot", default="panda")
    _add_scene_arguments(noisy, "SB,DB")
    noisy.add_argument("--layouts", default="paper,plan-entities,two-calls",
                       help="paper (4 calls a step), plan-entities, two-calls (the default "
                       "layout), no-lookahead (two-calls, one call after the other), rehearse "
                       "(the paper's calls, each action rehearsed first)")
    noisy.add_argument("--faults", help='JSON overrides of the noisy server\'s faults, e.g. '
                       '{"seed": 2, "keypoint_noise_px": 30}')
    noisy.add_argument("--out", default="bench-noisy")
    noisy.set_defaults(func=_noisy)


def _fake_server_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench fake-server`."""
    fake = kinds.add_parser("fake-server", help="serve a fake vision model on 127.0.0.1 "
                            "(answers like a good model, plus the faults you ask for)")
    fake.add_argument("--protocol", choices=("openai", "ollama"), default="openai")
    fake.add_argument("--port", type=int, default=8001)
    fake.add_argument("--coords", choices=("pixels", "norm1000", "norm1"), default="pixels")
    fake.add_argument("--faults", help='JSON Faults, e.g. {"seed": 1, "keypoint_noise_px": 20, '
                      '"wrong_object": 0.25, "broken_json": 0.15}')
    fake.set_defaults(func=_fake_server)


def _service_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench service`."""
    service = kinds.add_parser("service", help="submit jobs over HTTP at a concurrency and "
                               "report job wall time and read latency")
    service.add_argument("--url", default="http://127.0.0.1:8000")
    service.add_argument("--start", action="store_true",
                         help="start a server of our own on a free port with a temporary DB")
    service.add_argument("--workers", type=int, help="worker processes of --start's server "
                         "(default: the concurrency)")
    service.add_argument("--jobs", type=int, default=10)
    service.add_argument("--concurrency", type=int, default=1)
    service.add_argument("--robot", default="panda")
    service.add_argument("--scene", default="SB")
    service.add_argument("--placement", default='{"x": 0, "y": 0, "z": 0}')
    service.add_argument("--models", help="JSON {module: model id}")
    service.add_argument("--sample-s", type=float, default=0.1,
                         help="interval of the job and trace reads sampled while jobs run")
    service.add_argument("--json", help="also write the report as JSON to this file")
    service.set_defaults(func=_service)


def _stops_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench stops`."""
    stops = kinds.add_parser("stops", help="safety stops at random moments of SB jobs: "
                             "request-to-halt and request-to-parked latency per pace and phase")
    stops.add_argument("--stops", type=int, default=60, help="stops per pace")
    stops.add_argument("--paces", default="1,0",
                       help="wall seconds per simulated second: 1 real time, 0 full speed")
    stops.add_argument("--seed", type=int, default=0, help="seed for the moments of the stops")
    stops.add_argument("--budget-s", type=float, default=420.0,
                       help="per pace: no new stop after this many seconds")
    stops.add_argument("--worker-nice", type=int,
                       help="the worker's niceness (default: the service's, ACTFLEX_WORKER_NICE)")
    stops.add_argument("--out", default="docs/results/stops", help="where stops.csv goes")
    stops.add_argument("--store", help="keep the stores (one SQLite file per pace) here "
                       "instead of a temporary folder")
    stops.set_defaults(func=_stops)


def _access_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench access`."""
    access = kinds.add_parser("access", help="admission control under a burst of submissions "
                              "(429s), per-key shares, and what a key costs a read")
    access.add_argument("--burst", type=int, default=100, help="concurrent submissions")
    access.add_argument("--concurrency", type=int, default=16)
    access.add_argument("--max-queued", type=int, default=50, help="the server's queue limit")
    access.add_argument("--per-key", type=int, default=30, help="the server's per-key share")
    access.add_argument("--out", default="docs/results/access", help="where access.csv goes")
    access.set_defaults(func=_access)


def _store_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench store`."""
    store = kinds.add_parser("store", help="the shared store under load: contending claims, "
                             "API reads while workers write, a killed worker and a database "
                             "restart mid-run; on PostgreSQL and/or SQLite")
    store.add_argument("--backend", default="postgresql",
                       choices=["postgresql", "sqlite", "both"])
    store.add_argument("--scenarios", default="claims,reads,chaos",
                       help="any of claims, reads, chaos and grid (a small grid run by two "
                            "separate actflex worker processes)")
    store.add_argument("--url", help="a PostgreSQL server to make the databases on (default: "
                       "a throw-away cluster; the restart needs one)")
    store.add_argument("--claim-workers", type=int, default=16)
    store.add_argument("--claims", type=int, default=2000)
    store.add_argument("--writers", type=int, default=8)
    store.add_argument("--seconds", type=float, default=20.0, help="how long reads are timed")
    store.add_argument("--chaos-jobs", type=int, default=8)
    store.add_argument("--chaos-workers", type=int, default=2)
    store.add_argument("--robots", default="panda", help="grid: as bench grid takes them")
    store.add_argument("--products", default="SB,DB", help="grid")
    store.add_argument("--placements", default="random:4", help="grid")
    store.add_argument("--rounds", type=int, default=2,
                       help="grid: runs per backend, alternating which goes first")
    store.add_argument("--json", help="also write the results as JSON to this file")
    store.set_defaults(func=_store)


def _memory_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench memory`."""
    memory = kinds.add_parser("memory", help="jobs in a row of one product whose part's top "
                              "centre will not hold the cup, with episodic memory on and off")
    memory.add_argument("--product", default="SB")
    memory.add_argument("--part", default="lid", help="the part without a seal at its centre")
    memory.add_argument("--radius", type=float, default=0.03, help="m around the top centre")
    memory.add_argument("--jobs", type=int, default=5, help="jobs per series")
    memory.add_argument("--robot", default="panda")
    memory.add_argument("--out", default="bench-memory", help="where memory.csv goes")
    memory.set_defaults(func=_memory)


def _worker_memory_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench worker-memory`."""
    parser = kinds.add_parser("worker-memory", help="one worker's resident memory over many "
                              "jobs in a row (the service's worker loop in this process)")
    parser.add_argument("--jobs", type=int, default=300)
    parser.add_argument("--realism", default="realistic", help="none, mild, realistic, harsh")
    parser.add_argument("--product", default="SB")
    parser.add_argument("--out", default="bench-worker-memory",
                        help="where worker_memory.csv goes")
    parser.set_defaults(func=_worker_memory)


def _order_arguments(parser: argparse.ArgumentParser, orders: list[str], default: str,
                     order_help: str) -> None:
    """The options `bench rehearsal` and `bench features` share: products, placements, robot
    and the plans' order."""
    parser.add_argument("--products", default="SB,DB,FB")
    parser.add_argument("--placements", default="paper", help="paper, random:N or JSON")
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--order", choices=orders, default=default, help=order_help)


def _rehearsal_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench rehearsal`."""
    rehearsal = kinds.add_parser("rehearsal", help="plans in the wrong order (a cell before "
                                 "the lid on it), with rehearsal before each pick on and off")
    _order_arguments(rehearsal, ["wrong", "right"], "wrong",
                     "right: the plans as decoded (rehearsal's cost alone)")
    rehearsal.add_argument("--cover", metavar="PART",
                           help='scene_options.cover of every job: PART (e.g. "lid") hides what '
                           "lies under it from the camera until it is lifted")
    rehearsal.add_argument("--out", default="bench-rehearsal", help="where rehearsal.csv goes")
    rehearsal.set_defaults(func=_rehearsal)


def _features_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench features`."""
    features = kinds.add_parser("features", help="rehearsal and memory both on against both "
                                "off: wall time, model calls and outcomes per job")
    _order_arguments(features, ["right", "wrong", "both"], "both",
                     "right: plans as decoded; wrong: bottom-first plans")
    features.add_argument("--realism", help="a realism level for every cell (app/sim/realism.py)")
    features.add_argument("--out", default="bench-features", help="where features.csv goes")
    features.set_defaults(func=_features)
