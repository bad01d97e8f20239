"""The `actflex bench` subcommands of the trust and plan-check work: `stop-trouble`,
`decode-bombs`, `fuzz`, `example-arms` and `reconcile` (registered by app/bench/cli.py)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


def split_names(raw: str) -> list[str]:
    """A comma-separated option as its non-empty items."""
    return [n.strip() for n in raw.split(",") if n.strip()]


def _stop_trouble(args: argparse.Namespace) -> None:
    from app.bench.stop_trouble import TroubleSpec, run_trouble

    spec = TroubleSpec(conditions=tuple(split_names(args.conditions)), stops=args.stops,
                       lock_s=args.lock_s, streams=args.streams, out=Path(args.out))
    _, summary = run_trouble(spec)
    print("\n".join(summary))
    print(f"wrote {spec.out / 'stop-trouble.csv'} and {spec.out / 'summary.md'}")


def _decode_bombs(args: argparse.Namespace) -> None:
    from app.bench.decode_bombs import run_bombs

    env = {"ACTFLEX_DECODE_MEMORY_MB": str(args.memory_mb)} if args.memory_mb else {}
    report = run_bombs(args.count, env)
    for answer in report["answers"]:
        print(f"{answer['status']} after {answer['seconds']} s ({answer['reason']})")
    print(f"bomb {report['bomb_mib']} MiB; API {report['api_idle_mib']} MiB idle, "
          f"{report['api_peak_mib']} MiB at most; decode children {report['decoders_peak_mib']} "
          "MiB at most")


def _fuzz(args: argparse.Namespace) -> None:
    import random
    import subprocess

    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(1, 2**31)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "ACTFLEX_FUZZ_SEED": str(seed), "ACTFLEX_FUZZ_OUT": str(out.resolve()),
           "ACTFLEX_FUZZ_EXAMPLES": str(args.examples)}
    print(f"schemathesis, seed {seed}, {args.examples} examples per operation and mode")
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "tests/api/test_schemathesis.py"], env=env)
    if out.exists():
        run = json.loads(out.read_text())
        print(f"{run['cases']} cases over {run['operations']} operations in {run['seconds']} s; "
              f"statuses {run['statuses']}; wrote {out}")
    raise SystemExit(done.returncode)


def _example_arms(args: argparse.Namespace) -> None:
    from app.bench.example_arms import ARMS, run_example_arms

    rows = run_example_arms(Path(args.share), split_names(args.arms) or list(ARMS))
    for row in rows:
        print(f"{row['arm']}: {row['status']}, every check passed: {row['ok']}, "
              f"{row['seconds']} s; failed: {row['failed'] or 'none'}")
    raise SystemExit(0 if all(row["ok"] for row in rows) else 1)


def _onboard(args: argparse.Namespace) -> None:
    from app.bench.onboard_arms import DEFAULT_ARMS, default_share, run_onboard_bench

    share = Path(args.share) if args.share else default_share()
    if share is None:
        raise SystemExit("example-robot-data is not installed: pip install "
                         "example-robot-data==6.0.0, or give --share")
    result = run_onboard_bench(share, split_names(args.arms) or DEFAULT_ARMS, Path(args.out),
                               jobs=not args.no_jobs)
    print((Path(args.out) / "summary.md").read_text())
    good = all(row["accepted_on_try"] and row.get("succeeded", 0) == len(row.get("jobs", []))
               and row.get("outside", {}).get("status", 422) == 422 for row in result["arms"])
    good = good and all(row["ok"] for row in result["old_templates"])
    raise SystemExit(0 if good else 1)


def _reconcile(args: argparse.Namespace) -> None:
    from app.bench.reconcile_bench import ReconcileSpec, run_reconcile_bench, summarise

    spec = ReconcileSpec(robots=split_names(args.robots), products=split_names(args.products),
                         placements=[int(i) for i in split_names(args.placements)],
                         plans=split_names(args.plans), out=Path(args.out))
    lines = summarise(run_reconcile_bench(spec))
    (spec.out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {spec.out / 'reconcile.csv'} and {spec.out / 'summary.md'}")


def _stop_trouble_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench stop-trouble`."""
    trouble = kinds.add_parser("stop-trouble", help="safety stops while the store is locked, "
                               "its disk full, or hundreds of event streams are open")
    trouble.add_argument("--conditions", default="calm,locked,disk_full,streams",
                         help="comma-separated: calm, locked, disk_full (needs root), streams")
    trouble.add_argument("--stops", type=int, default=3, help="stops per condition")
    trouble.add_argument("--lock-s", type=float, default=10.0,
                         help="how long the lock or the full disk lasts")
    trouble.add_argument("--streams", type=int, default=400, help="idle event streams")
    trouble.add_argument("--out", default="docs/results/stop-trouble",
                         help="where stop-trouble.csv and summary.md go")
    trouble.set_defaults(func=_stop_trouble)


def add_trust_parsers(kinds: argparse._SubParsersAction) -> None:
    """Register this module's subcommands."""
    _stop_trouble_parser(kinds)
    rec = kinds.add_parser("reconcile", help="plans that under-count (a fake goal model) and "
                           "the right plan, with pipeline.reconcile amend and off")
    rec.add_argument("--robots", default="panda,ur10")
    rec.add_argument("--products", default="FB,DB,SBDS,DBDS")
    rec.add_argument("--placements", default=",".join(map(str, range(18))),
                     help="indices into the paper's 18 placements")
    rec.add_argument("--plans", default="right,one,no-lid")
    rec.add_argument("--out", default="bench-reconcile")
    rec.set_defaults(func=_reconcile)
    arms = kinds.add_parser("example-arms", help="dry-run docs/examples/robots/ (ur5, xarm7, "
                            "jaco) as packages from example-robot-data 6.0.0's share folder")
    arms.add_argument("--share", required=True,
                      help="the wheel's cmeel.prefix/share folder")
    arms.add_argument("--arms", default="", help="comma-separated (default: all three)")
    arms.set_defaults(func=_example_arms)
    board = kinds.add_parser("onboard", help="three arms of example-robot-data onboarded from "
                             "the package as shipped (docs/examples/robots/onboard/): tries to "
                             "acceptance, the advice, SB/DB/FB jobs at the envelope's corners, "
                             "and the built-in templates")
    board.add_argument("--share", default="", help="the wheel's cmeel.prefix/share folder "
                       "(default: the installed example-robot-data)")
    board.add_argument("--arms", default="", help="comma-separated (default: ur3, so100; "
                       "also panda_erd, panda_derived, panda_hand_erd, ur3_adjust, ur10_erd, "
                       "talos_arm, tiago_arm, tiago_floor, pr2_floor, tiago_pro)")
    board.add_argument("--out", default="docs/results/onboard")
    board.add_argument("--no-jobs", action="store_true", help="only the dry runs and uploads")
    board.set_defaults(func=_onboard)
    fuzz = kinds.add_parser("fuzz", help="schemathesis over the whole API with a fresh seed "
                            "(the suite's run is derandomized): no 5xx, every answer as documented")
    fuzz.add_argument("--seed", type=int, help="default: a new random seed, printed")
    fuzz.add_argument("--examples", type=int, default=100,
                      help="examples per operation and generation mode")
    fuzz.add_argument("--out", default="docs/results/fuzz/schemathesis.json")
    fuzz.set_defaults(func=_fuzz)
    bombs = kinds.add_parser("decode-bombs", help="40 MP 16-bit PNGs sent to /api/cad/decode "
                             "at once: the answers and the memory of the API and its decoders")
    bombs.add_argument("--count", type=int, default=4, help="bombs sent together")
    bombs.add_argument("--memory-mb", type=int, help="ACTFLEX_DECODE_MEMORY_MB for the service")
    bombs.set_defaults(func=_decode_bombs)
