"""Physical bounds of the parameters the diagnosis fits (SI units)."""

from __future__ import annotations

import math

from twin.diagnose.calibrate import Param, default_param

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
