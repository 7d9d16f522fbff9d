"""Velocity weakening at the bit (Stribeck curve)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import (
    EFFECTS,
    BitContext,
    EffectBase,
    KernelSpec,
    Range,
    Ranges,
    State,
    above,
    sign,
)


def peak_nm(delta_mu: float, wob_n: float, radius_m: float) -> float:
    """The excess breakaway torque delta_mu * WOB * R_b (class docstring)."""
    return delta_mu * wob_n * radius_m


def excess_kinetic_nm(
    delta_mu: float, omega_s: float, wob_n: float, radius_m: float, omega_rad_s: float
) -> float:
    """The excess sliding torque delta_mu * WOB * R_b * exp(-|w| / omega_s) * sign(w)."""
    decay = math.exp(-abs(omega_rad_s) / omega_s)
    return peak_nm(delta_mu, wob_n, radius_m) * decay * sign(omega_rad_s)


@EFFECTS.register("stribeck")
@dataclass(frozen=True, slots=True)
class Stribeck(EffectBase):
    """Extra bit friction that decays with speed, on top of any law.

    T_static  += delta_mu * WOB * R_b
    T_kinetic += delta_mu * WOB * R_b * exp(-|w| / omega_s) * sign(w)

    This is the Stribeck curve F = (F_C + (F_S - F_C) g(v)) sgn(v), g(v) = exp(-|v|/v_s) of
    seed 003_9ed0fe971ef462ea Eq. (4-3)/(4-4) and the "Karnopp's model with an exponential
    decaying friction term" of seed 001_f77267d81116d73d (mu_b = mu_cb + (mu_sb - mu_cb)
    exp(-gamma_b |w|)), with the law's own torque as the Coulomb part. Only the excess
    delta_mu = mu_s - mu_k and the Stribeck speed omega_s (rad/s) are parameters: the law
    already carries the Coulomb level.
    """

    delta_mu: float = 0.2
    omega_s: float = 1.0

    RANGES: ClassVar[Ranges] = {
        "delta_mu": Range(
            0.0,
            1.0,
            "excess friction coefficient mu_s - mu_k (seed 003)",
            hi_open=True,
            fit=(0.002, 0.95),
            log=True,
        ),
        "omega_s": above(
            0.0, 1e3, source="Stribeck speed, rad/s (seed 003 Eq. 4-4)", fit=(0.05, 20.0), log=True
        ),
    }

    INVALID = ({"delta_mu": -0.1}, {"delta_mu": 1.5}, {"omega_s": 0.0}, {"omega_s": -1.0})

    def static_torque_nm(self, ctx: BitContext, static_nm: float, z: State) -> float:
        return static_nm + peak_nm(self.delta_mu, ctx.wob_n, ctx.radius_m)

    def kinetic_torque_nm(
        self, ctx: BitContext, omega_rad_s: float, kinetic_nm: float, z: State
    ) -> float:
        excess = excess_kinetic_nm(
            self.delta_mu, self.omega_s, ctx.wob_n, ctx.radius_m, omega_rad_s
        )
        return kinetic_nm + excess

    def kernel_spec(self) -> KernelSpec:
        return KernelSpec("stribeck", (self.delta_mu, self.omega_s))
