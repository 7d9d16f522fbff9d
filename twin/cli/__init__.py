"""The ``twin`` command. Each module in this package adds one subcommand through ``register``."""

from __future__ import annotations

import argparse
import importlib
import math
import pkgutil
import sys
from collections.abc import Callable, Sequence

from replay.units import UnitError, parse_quantity
from twin.errors import EXPECTED_ERRORS
from twin.physics.base import Range, above, at_least
from twin.sim.simulator import MAX_DURATION_S, MAX_SPEED_RPM, MAX_STEP_S, MAX_WOB_N

# The ranges of the numeric flags, each checked by argparse before any work starts.
SPEED_RPM = Range(-MAX_SPEED_RPM, MAX_SPEED_RPM)
WOB_N = at_least(0.0, MAX_WOB_N)
STEP_S = above(0.0, MAX_STEP_S)
DURATION_S = above(0.0, MAX_DURATION_S)
TIME_S = at_least(0.0, MAX_DURATION_S)  # a time into a log
# seed 000 Sect. 2: a downhole sub samples at 10 kHz, the fastest acquisition in the seeds
RATE_HZ = above(0.0, 1e4)
PERCENT = at_least(0.0, 100.0)
COUNT = at_least(1, 10_000_000)
SEED = at_least(0, 2**32 - 1)  # numpy's seed range
ELEMENT_M = above(0.0, 2e4)  # a lumped element no longer than the deepest well (12.3 km)


UNITLESS = ("", "%")  # flags whose number takes no unit


def _value(text: str, unit: str, kind: type) -> float:
    """The flag's value in ``unit``: a plain number is in it already; a number with a unit
    (``55klbf``, ``120 RPM``, ``2 min``) is converted at this edge (``replay.units``)."""
    plain = _plain(text) if kind is float else None
    if kind is not float or unit in UNITLESS or plain is not None:
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind.__name__}") from None
    try:
        return parse_quantity(text, unit)
    except UnitError as err:
        raise argparse.ArgumentTypeError(f"{text!r}: {err}") from None


def bounded(rng: Range, unit: str = "", kind: type = float) -> Callable[[str], float]:
    """An argparse type: a number of ``kind`` inside ``rng``, else argparse's error naming
    the value and the range (``argument --srpm: 1e6 is outside [-1000 .. 1000] rpm``). A
    float flag with a unit also takes a quantity in any unit of its kind (``--wob 55klbf``),
    held to the same range once converted."""

    def parse(text: str) -> float:
        value = _value(text, unit, kind)
        if not (math.isfinite(value) and rng.contains(value)):
            shown = text if _plain(text) is not None else f"{text} ({value:g} {unit})"
            raise argparse.ArgumentTypeError(f"{shown} is outside {rng.text()} {unit}".rstrip())
        return value

    parse.__name__ = kind.__name__
    return parse


def _plain(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def sweep(rng: Range, unit: str = "") -> Callable[[str], str]:
    """An argparse type: ``START:STOP:COUNT`` or one value, the values inside ``rng`` (with
    units as ``bounded`` takes them) and COUNT within ``COUNT``; returned as text in
    ``unit`` for the sweep's own parser."""
    value, count = bounded(rng, unit), bounded(COUNT, kind=int)

    def parse(text: str) -> str:
        parts = text.split(":")
        if len(parts) not in (1, 3):
            raise argparse.ArgumentTypeError(f"{text!r}: expected START:STOP:COUNT or one value")
        bounds = [repr(value(part)) for part in parts[:2]]
        if len(parts) == 3:
            count(parts[2])
        return ":".join([*bounds, *parts[2:]])

    return parse


def replay_rate(text: str) -> str:
    """``--rate``: 'max' or a speed-up factor in (0, 1e6]; kept as text for the player."""
    if text != "max":
        bounded(above(0.0, 1e6))(text)
    return text


def names(text: str) -> list[str]:
    """A comma list of names (``--effects a,b``, ``--topics``, ``--fit``), spaces ignored."""
    found = [n.strip() for n in text.split(",") if n.strip()]
    if not found:
        raise argparse.ArgumentTypeError(f"no name in {text!r}: give NAME[,NAME...]")
    return found


def add_metrics_option(p: argparse.ArgumentParser) -> None:
    """``--metrics HOST:PORT``: a long-lived service's Prometheus endpoint (off by default)."""
    p.add_argument(
        "--metrics",
        metavar="HOST:PORT",
        default=None,
        help="serve Prometheus metrics on http://HOST:PORT/metrics (port 0: a free one)",
    )


def add_zenoh_options(p: argparse.ArgumentParser) -> None:
    """``--connect`` and ``--config``: how a service reaches the Zenoh network."""
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="router endpoint, repeatable (default: tcp/127.0.0.1:7447, or an embedded router)",
    )
    p.add_argument("--config", default=None, help="Zenoh JSON5 configuration file")


def add_fleet_options(p: argparse.ArgumentParser) -> None:
    """``--scheduler`` and ``--workers``: where a batch of logs runs (``twin.fleet``)."""
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="a batch: the Dask scheduler to run on (default: a local cluster)",
    )
    p.add_argument(
        "--workers",
        type=bounded(COUNT, kind=int),
        default=None,
        help="a batch: processes of the local cluster (default: one per core)",
    )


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
