"""``twin status``: live services of a rig (or all rigs), their rates, drops, rejected inputs,
filter health and last alert."""

from __future__ import annotations

import argparse

from twin.cli import add_zenoh_options


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "status", help="live services (liveliness), rates, drops, rejects, filter, last alert"
    )
    add_zenoh_options(p)
    p.add_argument("--rig-id", default="all", help="rig id, or 'all' (default)")
    p.add_argument(
        "--wait",
        type=float,
        default=2.5,
        metavar="S",
        help="watch the traffic for S s: rates need two health reports, 1 s apart (default 2.5)",
    )
    p.add_argument("--json", action="store_true", help="print the status as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from twin.status import observe, table, to_json

    rigs = observe(args.connect, args.config, args.rig_id, args.wait)
    print(to_json(rigs) if args.json else table(rigs))
    return 0
