"""``twin replay``: publish an MCAP log on Zenoh with its own timing scaled by a rate."""

from __future__ import annotations

import argparse
import functools
import sys

from twin.cli import TIME_S, add_zenoh_options, bounded, replay_rate


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="publish a log on drill/<rig-id>/<topic> over Zenoh")
    p.add_argument("log", help="MCAP log (a truncated or damaged file replays what it holds)")
    p.add_argument("--rig-id", required=True, help="rig id of the key expressions")
    p.add_argument(
        "--rate",
        type=replay_rate,
        default="1",
        help="speed-up of the log's timing: 1, 10, ... or max",
    )
    p.add_argument("--loop", action="store_true", help="start again at the end (time goes on)")
    p.add_argument(
        "--start", type=bounded(TIME_S, "s"), default=None, help="s from the log's first message"
    )
    p.add_argument(
        "--end", type=bounded(TIME_S, "s"), default=None, help="s from the log's first message"
    )
    p.add_argument("--with-truth", action="store_true", help="publish the truth topic too")
    add_zenoh_options(p)
    p.add_argument(
        "--wait-subscriber",
        type=bounded(TIME_S, "s"),
        default=2.0,
        metavar="S",
        help="wait up to S s for subscribers before publishing (default 2)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 if any sample went out while no router or subscriber was reachable",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from replay.player import ReplaySettings, open_log, parse_rate, replay_log
    from replay.topics import check_rig_id
    from replay.zenoh_io import open_service_session, stop_on_signals

    say = functools.partial(print, flush=True)
    warn = functools.partial(print, file=sys.stderr, flush=True)
    settings = ReplaySettings(
        rig_id=args.rig_id,
        rate=parse_rate(args.rate),
        loop=args.loop,
        start_s=args.start,
        end_s=args.end,
        with_truth=args.with_truth,
        wait_subscriber_s=args.wait_subscriber,
        progress=not args.no_progress,
    )
    check_rig_id(args.rig_id)
    log = open_log(args.log, say)
    session, how = open_service_session(args.connect, args.config)
    try:
        say(how)
        with stop_on_signals() as stop:
            report = replay_log(log, session, settings, stop)
        say(report.text())
    finally:
        session.close()
    if args.strict and report.unreached:
        warn(
            f"twin replay: error: {report.unreached} samples of {args.log} reached no "
            "subscriber (--strict)"
        )
        return 1
    return 0
