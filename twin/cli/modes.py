"""``twin modes``: natural frequencies of a rig."""

from __future__ import annotations

import argparse
import json

from twin.analysis.modes import BOUNDARIES, natural_frequencies
from twin.cli import COUNT, bounded
from twin.rig import load_rig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("modes", help="torsional natural frequencies of a rig")
    p.add_argument("rig", help="rig YAML")
    p.add_argument("--boundary", choices=BOUNDARIES, default="free")
    p.add_argument("--count", type=bounded(COUNT, kind=int), default=6)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    modes = natural_frequencies(load_rig(args.rig), args.boundary, args.count)
    if args.json:
        print(json.dumps(modes.to_dict()))
    else:
        print(f"{modes.elements} elements, {modes.boundary} boundary")
        for i, f in enumerate(modes.frequencies_hz):
            print(f"  mode {i}: {f:.4f} Hz")
    return 0
