"""The `actflex bench` subcommands of the operator's toolkit: `push`, the live trace push's
cost per job, `jaws`, the device by the Panda's own hand and by its cup, and `tools`, the cup,
the jaws and both on a changer where one tool cannot do a part (registered by
app/bench/cli.py; handlers import their bench lazily)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _push(args: argparse.Namespace) -> None:
    from app.bench.trace_push import PushSpec, run_push_bench, summary

    spec = PushSpec(pairs=args.pairs, product=args.product, out=Path(args.out))
    print(summary(run_push_bench(spec)))
    print(f"wrote push.csv in {spec.out}", file=sys.stderr)


def _jaws(args: argparse.Namespace) -> None:
    from app.bench.jaws import format_summary, format_table, run_jaws_bench
    from app.sim.bench import GRID

    realism = {"level": args.realism, "seed": args.seed} if args.realism else None
    rows = run_jaws_bench(args.product, GRID if args.grid else None, realism)
    print(format_summary(rows) if args.grid else format_table(rows))


def _tools(args: argparse.Namespace) -> None:
    from app.bench.tools import format_table, run_tools_bench

    print(format_table(run_tools_bench(tuple(args.robots.split(",")))))


def add_ops_parsers(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench push`, `jaws` and `tools`."""
    push = kinds.add_parser("push", help="the live trace push on (to a receiver of its own) "
                            "against off: wall time per job, side by side")
    push.add_argument("--pairs", type=int, default=20, help="jobs with and without the push")
    push.add_argument("--product", default="SB")
    push.add_argument("--out", default="bench-push", help="where push.csv goes")
    push.set_defaults(func=_push)
    jaws = kinds.add_parser("jaws", help="the device taken apart by the Panda's own hand and "
                            "by its cup: the tool each part got, the parts refused and why")
    jaws.add_argument("--product", default="DEVICE")
    jaws.add_argument("--grid", action="store_true", help="at each of the paper grid's 18 "
                      "placements, counted")
    jaws.add_argument("--realism", default=None, help="scene_options.realism level "
                      "(mild, realistic, harsh); default: a perfect camera")
    jaws.add_argument("--seed", type=int, default=0, help="the realism's seed")
    jaws.set_defaults(func=_jaws)
    tools = kinds.add_parser("tools", help="the cup, the jaws and both on a tool changer on "
                             "a cell that will not seal and cells packed 5 mm apart")
    tools.add_argument("--robots", default="ur10,ur10_jaws,ur10_changer")
    tools.set_defaults(func=_tools)
