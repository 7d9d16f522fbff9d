"""``twin estimate``: the twin's filter and smoother over an MCAP log, optionally scored."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from twin.cli import ELEMENT_M, STEP_S, WOB_N, add_fleet_options, bounded
from twin.estimate.config import SCORE_SKIP_S
from twin.fleet import Command, dispatch
from twin.physics.base import at_least


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("estimate", help="estimate the bit state over a log (offline twin)")
    p.add_argument(
        "log",
        nargs="+",
        help="MCAP log with surface (and downhole) topics; several, a directory or a glob: "
        "a batch, one result per log under --out",
    )
    p.add_argument("--rig", default=None, help="rig YAML (default: the log's rig record)")
    p.add_argument("--model", required=True, help="model YAML (law and effects)")
    p.add_argument(
        "--out",
        default=None,
        help="MCAP file for bit_state, bit_state_smoothed (a batch: a directory, one "
        "estimates.mcap per log)",
    )
    p.add_argument("--no-downhole", action="store_true", help="withhold the downhole stream")
    p.add_argument("--score", action="store_true", help="print JSON scores against truth")
    p.add_argument(
        "--score-skip",
        type=bounded(at_least(0.0, 3600.0), "s"),
        default=SCORE_SKIP_S,
        metavar="S",
        help=f"the start-up the score leaves out, s (default {SCORE_SKIP_S:g}: the filter "
        "settling)",
    )
    p.add_argument(
        "--wob", type=bounded(WOB_N, "N"), default=None, help="WOB (N) when no stream has it"
    )
    p.add_argument(
        "--dt", type=bounded(STEP_S, "s"), default=0.01, help="filter step, s (default 0.01)"
    )
    p.add_argument(
        "--element-length",
        type=bounded(ELEMENT_M, "m"),
        default=400.0,
        help="filter lumping, m (default 400)",
    )
    p.add_argument(
        "--downhole-clock-offset",
        type=float,
        default=None,
        metavar="S",
        help="downhole clock minus surface clock, s (default: the log's scenario record, "
        "else measured from the log)",
    )
    add_fleet_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    return dispatch(FLEET, args)


def estimate_log(args: argparse.Namespace) -> dict[str, Any]:
    """The command on the one log ``args.log``: prints and writes what it does; returns the
    summary figures of a batch."""
    from twin.api import estimate

    est = estimate(
        args.log,
        args.model,
        rig=args.rig,
        downhole=not args.no_downhole,
        wob_n=args.wob,
        dt_s=args.dt,
        element_length_m=args.element_length,
        downhole_clock_offset_s=args.downhole_clock_offset,
        out=args.out,
        score=args.score,
        score_skip_s=args.score_skip,
    )
    run_ = est.run
    for gap in run_.gaps:
        print(f"twin estimate: {args.log}: {gap.describe(run_.t0_ns)}", file=sys.stderr)
    if est.scores is not None:
        print(json.dumps(est.scores, indent=1))
    else:
        print(
            f"{len(run_.estimates)} bit_state, {len(run_.smoothed)} bit_state_smoothed"
            + (f" written to {args.out}" if args.out else "")
        )
    figures: dict[str, Any] = {
        "bit_state": len(run_.estimates),
        "bit_state_smoothed": len(run_.smoothed),
        "gaps": len(run_.gaps),
    }
    if est.scores is not None:
        figures["rmse_pct_of_srpm"] = est.scores["realtime"]["all"].get("bit_rpm_rmse_pct_of_srpm")
    return figures


FLEET = Command("estimate", estimate_log, "log", out_name="estimates.mcap")
