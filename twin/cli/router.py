"""``twin router``: a Zenoh router for the twin's services."""

from __future__ import annotations

import argparse
import functools


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("router", help="run a Zenoh router (router mode of the Zenoh library)")
    p.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help="endpoint to listen on, repeatable (default tcp/127.0.0.1:7447)",
    )
    p.add_argument("--config", default=None, help="Zenoh JSON5 configuration file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from replay.router import router_settings, run_router
    from replay.zenoh_io import stop_on_signals

    with stop_on_signals() as stop:
        run_router(
            router_settings(args.listen, args.config), stop, functools.partial(print, flush=True)
        )
    return 0
