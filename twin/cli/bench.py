"""``twin bench``: speed figures measured side by side in one run."""

from __future__ import annotations

import argparse
import json

from twin.bench import bench_fleet, run_all


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmark figures (simulator vs its solve_ivp peers, ...)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--quick", action="store_true", help="one timed run a side, no RK45, short runs")
    p.add_argument(
        "--fleet",
        action="store_true",
        help="instead: a batch's cost against its logs and workers (JSON rows)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.fleet:
        print(json.dumps(bench_fleet(), indent=1))
        return 0
    figures = run_all(quick=args.quick)
    if args.json:
        print(json.dumps(figures, indent=1))
    else:
        # the lists (``sim_sides``) repeat the flat figures: they are for the JSON's readers
        for k, v in ((k, v) for k, v in figures.items() if not isinstance(v, list)):
            print(f"{k:40s} {v:.6g}" if isinstance(v, float) else f"{k:40s} {v}")
    return 0
