"""The ``twin`` command. Each module in this package adds one subcommand through ``register``."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from twin.errors import EXPECTED_ERRORS


def add_zenoh_options(p: argparse.ArgumentParser) -> None:
    """``--connect`` and ``--config``: how a service reaches the Zenoh network."""
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="router endpoint, repeatable (default: tcp/127.0.0.1:7447, or an embedded router)",
    )
    p.add_argument("--config", default=None, help="Zenoh JSON5 configuration file")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="twin", description="Digital twin of a rotating drill string (torsional dynamics)."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for mod in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{mod.name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except EXPECTED_ERRORS as err:
        print(f"twin {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
