"""``twin alerts``: stick-slip and formation-change alerts, live on Zenoh or on a log."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from twin.cli import (
    DURATION_S,
    PERCENT,
    add_fleet_options,
    add_metrics_option,
    add_zenoh_options,
    bounded,
)
from twin.fleet import Command, dispatch, is_batch
from twin.physics.base import above, at_least

if TYPE_CHECKING:
    from twin.alerts.node import NodeConfig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "alerts",
        help="stick-slip severity and formation-change alerts (Zenoh service or --offline LOG)",
    )
    p.add_argument("--rig-id", default=None, help="rig id of the key expressions (service)")
    add_zenoh_options(p)
    add_metrics_option(p)
    p.add_argument(
        "--offline",
        metavar="LOG.mcap",
        nargs="+",
        default=None,
        help="run on a log instead; several, a directory or a glob: a batch, one result per "
        "log under --out",
    )
    p.add_argument("--estimates", metavar="EST.mcap", default=None, help="bit_state log")
    p.add_argument("--out", default=None, help="a batch: the directory of its results")
    p.add_argument("--json", action="store_true", help="print the alert list as JSON")
    p.add_argument("--rig", default=None, help="rig YAML (bit radius; default: the log's)")
    p.add_argument("--map", default=None, help="stability map (twin map --out) for advice")
    p.add_argument(
        "--convention",
        choices=("srpm", "mean"),
        default="srpm",
        help="SS = (max-min)/(2 SRPM) (seed 000 Eq. 6, default) or /(2 mean bit speed)",
    )
    p.add_argument("--raise-class", choices=("mild", "moderate", "severe"), default="moderate")
    p.add_argument(
        "--thresholds",
        default="25,50,100",
        metavar="MILD,MODERATE,SEVERE",
        help="class thresholds of SS in %% (default 25,50,100)",
    )
    p.add_argument(
        "--hysteresis", type=bounded(PERCENT, "%"), default=10.0, help="class hysteresis, %% of SS"
    )
    p.add_argument(
        "--window",
        type=bounded(DURATION_S, "s"),
        default=20.0,
        help="SS window before a period is known, s",
    )
    p.add_argument(
        "--periods-per-window",
        type=bounded(above(0.0, 100.0)),
        default=1.5,
        help="SS window in stick-slip periods",
    )
    p.add_argument(
        "--bit-source",
        choices=("auto", "downhole", "bit_state"),
        default="auto",
        help="auto: measured downhole speed when present, estimated TOB when present",
    )
    p.add_argument(
        "--change-threshold",
        type=bounded(above(0.0, 100.0)),
        default=0.3,
        help="formation CUSUM threshold, relative change x s (default 0.3)",
    )
    p.add_argument(
        "--change-drift",
        type=bounded(at_least(0.0, 1.0)),
        default=0.05,
        help="formation CUSUM drift: relative change ignored (default 0.05)",
    )
    add_fleet_options(p)
    p.set_defaults(func=run)


def _config(args: argparse.Namespace, radius_m: float | None) -> NodeConfig:
    from dataclasses import replace

    from twin.alerts import AlertError
    from twin.alerts.node import AlertSettings, NodeConfig
    from twin.alerts.stickslip import StickSlipSettings, load_map

    try:
        mild, moderate, severe = (float(v) for v in args.thresholds.split(","))
    except ValueError as err:
        raise AlertError(
            f"--thresholds {args.thresholds!r}: expected MILD,MODERATE,SEVERE"
        ) from err
    ss = StickSlipSettings(
        convention=args.convention,
        mild_pct=mild,
        moderate_pct=moderate,
        severe_pct=severe,
        hysteresis_pct=args.hysteresis,
        raise_class=args.raise_class,
        default_window_s=args.window,
        max_window_s=max(args.window, StickSlipSettings.max_window_s),
        periods_per_window=args.periods_per_window,
    )
    settings = AlertSettings(stick_slip=ss, bit_source=args.bit_source)
    settings = replace(
        settings,
        formation=replace(
            settings.formation,
            threshold_rel_s=args.change_threshold,
            drift_rel=args.change_drift,
        ),
    )
    if args.rig:
        from twin.rig import load_rig

        radius_m = load_rig(args.rig).bit_radius_m
    smap = load_map(args.map) if args.map else None
    return NodeConfig(settings, radius_m, smap)


def run(args: argparse.Namespace) -> int:
    from twin.alerts import AlertError

    if args.offline:
        if args.out and not is_batch(args.offline):
            raise AlertError("--out DIR is for a batch of logs: one log's alerts are printed")
        return dispatch(FLEET, args)
    if not args.rig_id:
        raise AlertError("give --rig-id R for the service, or --offline LOG.mcap")
    from twin.alerts.service import serve

    return serve(
        args.rig_id, args.connect, args.config, lambda r: _config(args, r), metrics=args.metrics
    )


def alerts_log(args: argparse.Namespace) -> dict[str, Any]:
    """The command on the one log ``args.offline``: prints what it does; returns the
    summary figures of a batch."""
    from twin.alerts.node import FORMATION_CHANGE, STICK_SLIP
    from twin.alerts.offline import dumps, run_offline

    result = run_offline(args.offline, _config(args, None), args.estimates)
    print(result.report(), file=sys.stderr)
    for gap in result.gaps:
        print(f"twin alerts: {args.offline}: {gap.describe(result.t0_ns)}", file=sys.stderr)
    if args.json:
        print(dumps(result))
    else:
        for r in result.records:
            clear = "active" if r["t_clear_s"] is None else f"{r['t_clear_s']:.2f} s"
            ss = "" if r["ss_pct"] is None else f" SS {r['ss_pct']:.0f} % ({r['convention']})"
            print(f"{r['kind']}: {r['t_raise_s']:.2f} s -> {clear}: {r['severity']}{ss}")
    kinds = [r["kind"] for r in result.records]
    peaks = [r["ss_pct"] for r in result.records if r["ss_pct"] is not None]
    return {
        STICK_SLIP: kinds.count(STICK_SLIP),
        FORMATION_CHANGE: kinds.count(FORMATION_CHANGE),
        "max_ss_pct": max(peaks, default=None),
        "gaps": len(result.gaps),
    }


FLEET = Command("alerts", alerts_log, "offline", single_only=("estimates",))
