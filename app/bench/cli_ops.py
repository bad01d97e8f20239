"""The `actflex bench` subcommands of the operator's toolkit: `push`, the live trace push's
cost per job (registered by app/bench/cli.py; handlers import their bench lazily)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _push(args: argparse.Namespace) -> None:
    from app.bench.trace_push import PushSpec, run_push_bench, summary

    spec = PushSpec(pairs=args.pairs, product=args.product, out=Path(args.out))
    print(summary(run_push_bench(spec)))
    print(f"wrote push.csv in {spec.out}", file=sys.stderr)


def add_ops_parsers(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench push`."""
    push = kinds.add_parser("push", help="the live trace push on (to a receiver of its own) "
                            "against off: wall time per job, side by side")
    push.add_argument("--pairs", type=int, default=20, help="jobs with and without the push")
    push.add_argument("--product", default="SB")
    push.add_argument("--out", default="bench-push", help="where push.csv goes")
    push.set_defaults(func=_push)
