"""``twin estimate``: the twin's filter and smoother over an MCAP log, optionally scored."""

from __future__ import annotations

import argparse
import json
import sys

from twin.cli import ELEMENT_M, STEP_S, WOB_N, bounded


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("estimate", help="estimate the bit state over a log (offline twin)")
    p.add_argument("log", help="MCAP log with surface (and downhole) topics")
    p.add_argument("--rig", default=None, help="rig YAML (default: the log's rig record)")
    p.add_argument("--model", required=True, help="model YAML (law and effects)")
    p.add_argument("--out", default=None, help="MCAP file for bit_state, bit_state_smoothed")
    p.add_argument("--no-downhole", action="store_true", help="withhold the downhole stream")
    p.add_argument("--score", action="store_true", help="print JSON scores against truth")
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from twin.estimate.config import FilterConfig
    from twin.estimate.offline import estimate_file
    from twin.physics.model import load_model
    from twin.rig import load_rig

    config = FilterConfig(
        dt_s=args.dt,
        element_length_m=args.element_length,
        use_downhole=not args.no_downhole,
        wob_default_n=args.wob,
    )
    chain = load_rig(args.rig) if args.rig else None
    run_, scores = estimate_file(
        args.log,
        load_model(args.model),
        chain=chain,
        config=config,
        out=args.out,
        with_score=args.score,
        downhole_clock_offset_s=args.downhole_clock_offset,
        say=lambda line: print(line, file=sys.stderr),
    )
    for gap in run_.gaps:
        print(f"twin estimate: {args.log}: {gap.describe(run_.t0_ns)}", file=sys.stderr)
    if scores is not None:
        print(json.dumps(scores, indent=1))
    else:
        print(
            f"{len(run_.estimates)} bit_state, {len(run_.smoothed)} bit_state_smoothed"
            + (f" written to {args.out}" if args.out else "")
        )
    return 0
