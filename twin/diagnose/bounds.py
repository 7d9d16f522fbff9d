"""The parameters the diagnosis fits and their physical bounds (SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Param:
    """One fitted parameter: name, physical bounds and whether to search on a log scale."""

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


def default_param(name: str, value: float) -> Param:
    """Bounds of a parameter without a better prior: from 1e-4 to 10 times a positive value
    (log scale; a default is a physical order of magnitude, not a close guess), [0, 1]
    otherwise."""
    if value > 0:
        return Param(name, value * 1e-4, value * 10.0, log=True)
    return Param(name, 0.0, 1.0)


# The few parameters fitted per built-in effect and their physical bounds (SI). Others keep
# their defaults: geometry the user knows (depth interval, contact radius), filter constants.
FIT_SPECS: dict[str, tuple[Param, ...]] = {
    "stribeck": (Param("delta_mu", 0.002, 0.95, log=True), Param("omega_s", 0.05, 20.0, log=True)),
    "hysteresis": (Param("beta1", 0.002, 0.95, log=True), Param("beta2", 0.01, 100.0, log=True)),
    "bit_lobes": (Param("a", 0.002, 0.9, log=True), Param("phase_rad", -math.pi, math.pi)),
    "borehole_friction": (Param("mu", 0.002, 1.0, log=True),),
    "formation_change": (Param("t", 0.0, 1.0), Param("mu_scale", 0.2, 5.0, log=True)),
    "sensor_delay": (Param("delay_s", 0.0, 5.0),),
    "mud_damping": (Param("c_per_m", 3.2e-5, 3.2e-1, log=True),),
    "topdrive_control": (Param("kp", 1.0, 1e5, log=True), Param("ki", 0.1, 1e4, log=True)),
    "axial_coupling": (Param("cutting_n_m", 1e6, 1e10, log=True),),
}


def param_for(name: str, value: float, t_range_s: tuple[float, float]) -> Param:
    """The search range of a named parameter (``effect.param``, ``law.param``, ``rig...``):
    the table above for effects, a decade around the current value otherwise."""
    owner, _, key = name.partition(".")
    for p in FIT_SPECS.get(owner, ()):
        if p.name == key:
            if owner == "formation_change" and key == "t":
                return Param(name, t_range_s[0], t_range_s[1])
            return Param(name, p.lo, p.hi, p.log)
    return default_param(name, value)
