"""``twin calibrate``: gray-box identification of rig, law and effect parameters from a log."""

from __future__ import annotations

import argparse
import sys

from twin.cli import COUNT, STEP_S, bounded, names


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate", help="fit rig/law/effect parameters to a log (free-run simulation error)"
    )
    p.add_argument("log", help="MCAP log")
    p.add_argument("--rig", default=None, help="rig YAML (default: the log's rig record)")
    p.add_argument("--model", required=True, help="model YAML")
    p.add_argument(
        "--fit",
        required=True,
        type=names,
        metavar="NAME,...",
        help="parameters: rig.<inertias|stiffness|damping|ground_damping>.<i>, law.<p>, "
        "<effect>.<p>",
    )
    p.add_argument("--out", required=True, help="fitted model YAML")
    p.add_argument(
        "--rig-out",
        default=None,
        help="fitted rig YAML when rig parameters are fitted "
        "(default: next to --out, <stem>.rig.yaml)",
    )
    p.add_argument(
        "--window",
        default=None,
        metavar="S:E",
        help="fit window, s of log (default: the first half)",
    )
    p.add_argument(
        "--validation",
        default=None,
        metavar="S:E",
        help="validation window (default: the log after the fit window, else before)",
    )
    p.add_argument(
        "--dt", type=bounded(STEP_S, "s"), default=None, help="simulation step, s (default: auto)"
    )
    p.add_argument(
        "--iterations",
        type=bounded(COUNT, kind=int),
        default=12,
        help="least-squares budget per stage",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from twin.diagnose.calibrate import run_calibration

    result = run_calibration(
        args.log,
        args.rig,
        args.model,
        args.fit,
        args.window,
        args.validation,
        args.dt,
        args.iterations,
        say=lambda line: print(line, file=sys.stderr),
    )
    print(result.text())
    written = result.write(args.out, args.rig_out)
    for path in written:
        print(f"wrote {path}")
    return 0
