"""``twin diagnose``: compare a model with a log, show where it fails, find the missing
effect (and, with ``--ladder``, add the suggestions while the error falls)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from replay.units import UNIT_SYSTEMS, describe_systems
from twin.cli import COUNT, STEP_S, add_fleet_options, bounded, names
from twin.fleet import Command, dispatch


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "diagnose", help="compare a model with a log and find the missing physical effect"
    )
    p.add_argument(
        "log",
        nargs="+",
        help="MCAP log (twin generate, twin import, twin record); several, a directory or a "
        "glob: a batch, one result directory per log under --out",
    )
    p.add_argument("--model", required=True, help="model YAML")
    p.add_argument("--rig", default=None, help="rig YAML (default: the log's rig record)")
    p.add_argument("--out", required=True, help="directory for diagnosis.json and report.html")
    p.add_argument("--window", default=None, metavar="S:E", help="analysis window, s of log")
    p.add_argument("--ladder", action="store_true", help="add the best suggestions one by one")
    p.add_argument(
        "--residual",
        choices=("arx",),
        default=None,
        help="also fit a non-physical residual model (reported separately)",
    )
    p.add_argument(
        "--effects",
        default=None,
        type=names,
        metavar="NAME,...",
        help="candidate effects (default: every registered effect not in the model)",
    )
    p.add_argument(
        "--dt", type=bounded(STEP_S, "s"), default=None, help="simulation step, s (default: auto)"
    )
    p.add_argument(
        "--jobs",
        type=bounded(COUNT, kind=int),
        default=None,
        help="processes fitting candidates in parallel (default: up to 2; a batch fits "
        "each log in its worker)",
    )
    p.add_argument(
        "--units",
        choices=UNIT_SYSTEMS,
        default="si",
        help=f"units of the report's channel plots: {describe_systems()}; default si",
    )
    add_fleet_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    return dispatch(FLEET, args)


def diagnose_log(args: argparse.Namespace) -> dict[str, Any]:
    """The command on the one log ``args.log``: prints and writes what it does; returns the
    summary figures of a batch."""
    from twin.api import diagnose

    out = Path(args.out)
    data = diagnose(
        args.log,
        args.model,
        rig=args.rig,
        window=args.window,
        ladder=args.ladder,
        residual=args.residual,
        effects=args.effects,
        dt_s=args.dt,
        jobs=args.jobs,
        out=out,
        units=args.units,
        progress=True,
    )
    print(data["verdict"])
    for i, s in enumerate(data["suggestions"], 1):
        print(
            f"  {i}. {s['effect']}: {s['channel']} RMSE {s['rmse_before']:.4g} -> "
            f"{s['rmse_after']:.4g} ({s['reduction_pct']:.0f} %), params "
            + ", ".join(f"{k}={v['value']:.4g}" for k, v in s["fitted"].items())
        )
    for r in data.get("ladder", []):
        print(
            f"  ladder {r['model']}: validation error {r['validation_cost']:.4g} "
            f"({r['reduction_pct_vs_base']:.0f} % below base)"
        )
    print(f"wrote {out / 'diagnosis.json'} and {out / 'report.html'}")
    best = data["suggestions"][0] if data["suggestions"] else {}
    return {"missing_effect": best.get("effect"), "reduction_pct": best.get("reduction_pct")}


# A batch runs one log per worker process, and a worker's fit stays in it: the processes
# of --jobs would compete with the other workers (and a Dask worker may not fork them).
FLEET = Command(
    "diagnose", diagnose_log, "log", out_name="", single_only=("jobs",), fixed={"jobs": 1}
)
