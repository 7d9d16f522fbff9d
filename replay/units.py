"""Unit conversion at the edges: everything inside the twin is SI (rad/s, N·m, N, m, s)."""

from __future__ import annotations

import math
from functools import lru_cache

import pint

from replay import ReplayError

ureg = pint.UnitRegistry()
ureg.define("rpm = revolution / minute")
ureg.define("klbf = 1000 * force_pound")
ureg.define("kft = 1000 * foot")

RAD_S_PER_RPM = 2.0 * math.pi / 60.0
NM_PER_KLBF_FT = float((1.0 * ureg("klbf * ft")).to("N * m").magnitude)


class UnitError(ReplayError):
    """A unit is unknown or does not fit the quantity."""


@lru_cache(maxsize=256)
def _factor(unit: str, si_unit: str) -> tuple[float, float]:
    try:
        q0 = ureg.Quantity(0.0, unit).to(si_unit).magnitude
        q1 = ureg.Quantity(1.0, unit).to(si_unit).magnitude
    except (pint.errors.UndefinedUnitError, pint.errors.DimensionalityError, AttributeError) as err:
        raise UnitError(f"cannot convert unit {unit!r} to {si_unit!r}: {err}") from err
    return float(q1 - q0), float(q0)


def to_si(value: float, unit: str, si_unit: str) -> float:
    """Convert ``value`` in ``unit`` to ``si_unit`` (affine-safe, cached)."""
    scale, offset = _factor(unit, si_unit)
    return value * scale + offset


def rpm_to_rad_s(rpm: float) -> float:
    return rpm * RAD_S_PER_RPM


def rad_s_to_rpm(omega_rad_s: float) -> float:
    return omega_rad_s / RAD_S_PER_RPM
