"""``twin up``: router, replay, twin, alert node and recorder on one machine, a live view,
then the recording and a diagnosis report."""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

from twin.cli import DURATION_S, SEED, bounded, replay_rate


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "up",
        help="one-command demo: replay a log (default: a generated field log) through the "
        "twin, alerts and recorder with a live view; writes the recording and a report",
    )
    p.add_argument("log", nargs="?", default=None, help="MCAP log (default: generated)")
    p.add_argument(
        "--rate",
        type=replay_rate,
        default="10",
        help="replay speed-up: 1, 10, ... or max (default 10)",
    )
    p.add_argument("--out", default="out", help="output directory (default out)")
    p.add_argument(
        "--duration",
        type=bounded(DURATION_S, "s"),
        default=None,
        metavar="S",
        help="s of generated log (default 240), or of the given log from its start",
    )
    p.add_argument("--rig-id", default="demo", help="rig id of the key expressions")
    p.add_argument(
        "--seed", type=bounded(SEED, kind=int), default=0, help="seed of the generated log"
    )
    p.add_argument("--rig", default=None, help="rig YAML (default: the log's scenario's)")
    p.add_argument("--model", default=None, help="twin model YAML (default: the scenario's)")
    p.add_argument(
        "--effects",
        default=None,
        metavar="NAME,...",
        help="candidate effects of the diagnosis (default: every registered one)",
    )
    p.add_argument("--no-report", action="store_true", help="no diagnosis report")
    view = p.add_mutually_exclusive_group()
    view.add_argument(
        "--live",
        dest="live",
        action="store_true",
        default=None,
        help="terminal view (default when stdout is a terminal)",
    )
    view.add_argument(
        "--lines",
        dest="live",
        action="store_false",
        help="a compact line every few seconds instead of the terminal view",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from replay.zenoh_io import stop_on_signals
    from twin.up import UpSettings, run_up

    say = functools.partial(print, flush=True)
    settings = UpSettings(
        out_dir=Path(args.out),
        log=Path(args.log) if args.log else None,
        rate=args.rate,
        duration_s=args.duration,
        rig_id=args.rig_id,
        seed=args.seed,
        rig=args.rig,
        model=args.model,
        effects=args.effects,
        live=args.live,
        report=not args.no_report,
    )
    with stop_on_signals() as stop:
        result = run_up(settings, stop, say)
    say(f"run directory: {result.run_dir} ({result.wall_s:.0f} s)")
    if result.recording:
        say(f"recording: {result.recording}")
    if result.report:
        say(f"report: {result.report}")
    for failure in result.failures:
        say(f"twin up: failed: {failure}")
    return 0 if result.ok else 1
