"""The parameters the diagnosis fits and their search bounds (SI units).

The search ranges are read from the laws' and effects' own ``RANGES`` (``Range.fit``), so a
search stays inside the physical range the parameter is checked against (one table).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from twin.physics.base import EFFECTS, Range
from twin.physics.model import Model


@dataclass(frozen=True)
class Param:
    """One fitted parameter: name, search bounds and whether to search on a log scale."""

    name: str
    lo: float
    hi: float
    log: bool = False

    def to_internal(self, v: float) -> float:
        return math.log(v) if self.log else v

    def to_physical(self, x: float) -> float:
        return math.exp(x) if self.log else x

    def bounds(self) -> tuple[float, float]:
        return self.to_internal(self.lo), self.to_internal(self.hi)


def default_param(name: str, value: float, physical: Range | None = None) -> Param:
    """Bounds of a parameter without a search range of its own: from 1e-4 to 10 times a
    positive value (log scale; a default is a physical order of magnitude, not a close
    guess), [0, 1] otherwise; either way inside its physical range, when it has one."""
    if value > 0:
        lo, hi, log = value * 1e-4, value * 10.0, True
    else:
        lo, hi, log = 0.0, 1.0, False
    if physical is not None:
        # the open ends of a range are kept out by a hair
        lo = max(lo, math.nextafter(physical.lo, math.inf) if physical.lo_open else physical.lo)
        hi = min(hi, math.nextafter(physical.hi, -math.inf) if physical.hi_open else physical.hi)
        log = log and lo > 0
    return Param(name, lo, hi, log)


def fitted_names(effect: str) -> list[str]:
    """The parameters fitted for an effect: those its ``RANGES`` give a search range (the
    others keep their defaults: geometry the user knows, filter constants); empty when
    none has one."""
    return [k for k, r in EFFECTS.get(effect).RANGES.items() if r.fit or r.fit_window]


def owner_of(name: str, model: Model) -> Any:
    """The law or effect of ``model`` a parameter ``law.x`` / ``effect.x`` belongs to."""
    owner = name.partition(".")[0]
    return model.law if owner == "law" else model.effect(owner)


def param_for(name: str, value: float, t_range_s: tuple[float, float], owner: Any = None) -> Param:
    """The search range of a named parameter (``effect.param``, ``law.param``, ``rig...``) of
    ``owner`` (the law or effect class, when there is one): its ``Range.fit``, the analysed
    window for a change time, else ``default_param`` inside its physical range."""
    key = name.partition(".")[2]
    physical = getattr(owner, "RANGES", {}).get(key)
    if physical is not None and physical.fit_window:
        return Param(name, t_range_s[0], t_range_s[1])
    if physical is not None and physical.fit is not None:
        return Param(name, *physical.fit, physical.log)
    return default_param(name, value, physical)
