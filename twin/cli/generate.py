"""``twin generate``: a realistic lab or field log from the simulator and sensor models."""

from __future__ import annotations

import argparse

from twin.cli import DURATION_S, RATE_HZ, SEED, bounded


def register(sub: argparse._SubParsersAction) -> None:
    from twin.generator.scenarios import SCENARIOS

    p = sub.add_parser("generate", help="generate a lab or field log (MCAP) with known truth")
    p.add_argument("scenario", choices=sorted(SCENARIOS), help="scenario (rig, model, sensors)")
    p.add_argument("--out", required=True, help="MCAP file to write")
    p.add_argument(
        "--duration",
        type=bounded(DURATION_S, "s"),
        default=None,
        help="s (default: the scenario's)",
    )
    p.add_argument(
        "--seed", type=bounded(SEED, kind=int), default=0, help="random seed of the sensor models"
    )
    p.add_argument(
        "--effect",
        action="append",
        default=[],
        metavar="NAME[:k=v,...]",
        help="add a registered effect to the truth model, repeatable "
        "(e.g. stribeck, bit_lobes:n=3,a=0.15, formation_change:t=40,mu_scale=1.3)",
    )
    p.add_argument(
        "--surface-hz", type=bounded(RATE_HZ, "Hz"), default=None, help="surface sample rate, Hz"
    )
    p.add_argument(
        "--downhole-hz", type=bounded(RATE_HZ, "Hz"), default=None, help="downhole sample rate, Hz"
    )
    p.add_argument("--t0", default="2024-01-01T00:00:00Z", help="ISO 8601 time of the log's start")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from replay.importers import parse_t0
    from twin.generator import GenerateSettings, generate, parse_effect

    settings = GenerateSettings(
        scenario=args.scenario,
        duration_s=args.duration,
        seed=args.seed,
        effects=tuple(parse_effect(e) for e in args.effect),
        surface_hz=args.surface_hz,
        downhole_hz=args.downhole_hz,
        t0_ns=parse_t0(args.t0),
    )
    print(generate(settings, args.out).text())
    return 0
