"""``twin corpus list|build``: the foreign validation corpus of the wave-equation generator."""

from __future__ import annotations

import argparse
import json
import sys

from twin.cli import bounded
from twin.errors import UnknownNameError
from twin.physics.base import above
from twin.wavesim.corpus import PARTS, build, cases


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("corpus", help="logs of the independent wave-equation generator")
    kinds = p.add_subparsers(dest="action", required=True)
    parts = (*PARTS, "all")
    ls = kinds.add_parser("list", help="the cases, their part and what each hides")
    ls.add_argument("--part", choices=parts, default="all")
    ls.add_argument("--json", action="store_true", help="print JSON")
    ls.set_defaults(func=run_list)
    b = kinds.add_parser("build", help="simulate and import cases into a directory")
    b.add_argument("out", help="directory for the CSV, column maps, MCAP logs and corpus.json")
    b.add_argument("--part", choices=parts, default="tuning")
    b.add_argument("--case", action="append", default=[], help="only this case (repeatable)")
    b.add_argument(
        "--duration",
        type=bounded(above(0.0, 3600.0, source="s"), "s"),
        default=None,
        help="seconds per log (default: the case's, 120 s)",
    )
    b.set_defaults(func=run_build)


def run_list(args: argparse.Namespace) -> int:
    entries = [c.manifest() for c in cases(args.part)]
    if args.json:
        print(json.dumps(entries, indent=1))
        return 0
    for e in entries:
        hidden = ", ".join(e["hidden"]) or "nothing"
        print(
            f"{e['name']:28s} {e['part']:9s} {e['srpm_rpm']:6.1f} rpm "
            f"{e['wob_n']:9.4g} N  hides {hidden}"
        )
    return 0


def run_build(args: argparse.Namespace) -> int:
    chosen = cases(args.part)
    if args.case:
        known = {c.name: c for c in cases("all")}
        for name in args.case:
            if name not in known:
                raise UnknownNameError("corpus case", name, known)
        chosen = [known[n] for n in args.case]
    manifest = build(
        args.out,
        chosen,
        args.duration,
        progress=lambda name: print(f"building {name}", file=sys.stderr),
    )
    print(f"{len(chosen)} logs in {args.out}; manifest {manifest}")
    return 0
