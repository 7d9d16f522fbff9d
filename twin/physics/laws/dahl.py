"""Dahl friction at the bit: a pre-sliding friction torque with memory."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import BAND, LAWS, MU, BitContext, LawBase, Range, Ranges, State, above


@LAWS.register("dahl")
@dataclass(frozen=True, slots=True)
class Dahl(LawBase):
    """Dahl friction, seed 003_9ed0fe971ef462ea Eq. 4-5 (the seed's garbled "v/F_C" read as
    Dahl's T/T_C):

        dT/dt = s0 * (1 - T/Tc * sign(w)) * w,   Tc = mu * WOB * R_b,   s0 = sigma0 * Tc.

    The memory z = (T,) is the friction torque itself (kinetic torque = T, odd in w and z);
    static (breakaway) torque = Tc, the bound T approaches while sliding. Dahl's stiffness s0
    (N·m/rad) is taken proportional to Tc, as contact stiffness grows with the load, so
    ``sigma0`` is in 1/rad and the law scales with WOB; seed 003 Table 4.1 (s0 = 0.0149,
    T_C = 0.1203 N·m, pin-on-disc rig) means sigma0 = 0.124 /rad. The default 20 /rad
    reaches 95 % of Tc within 0.15 rad (9 deg) of bit travel.

    In the travelled angle phi the equation is linear, dT/dphi = sigma0 * (Tc*sign(dphi) - T),
    and ``advance`` uses its exact solution over each stretch of constant direction of the
    step's linear speed ramp (split where it crosses zero), so T never overshoots +-Tc.
    T is clipped to the current Tc, which shrinks when WOB drops.
    """

    mu: float = 0.35
    sigma0: float = 20.0
    band: float = 1e-4

    state_size = 1

    RANGES: ClassVar[Ranges] = {
        "mu": Range(0.0, 2.0, MU, lo_open=True),
        # seed 003 Table 4.1 means 0.124 /rad; 1e4 /rad reaches Tc within 0.3 mrad of travel
        "sigma0": above(0.0, 1e4, source="Dahl stiffness per Tc, 1/rad (seed 003: 0.124)"),
        "band": BAND,
    }

    INVALID = (
        {"mu": 0.0},
        {"mu": -0.3},
        {"sigma0": 0.0},
        {"sigma0": -5.0},
        {"band": 0.0},
    )

    @property
    def stick_band_rad_s(self) -> float:  # type: ignore[override]
        return self.band

    def initial_state(self) -> State:
        return (0.0,)

    def static_torque_nm(self, ctx: BitContext, z: State) -> float:
        return self.mu * ctx.wob_n * ctx.radius_m

    def _held_nm(self, ctx: BitContext, z: State) -> float:
        tc = self.static_torque_nm(ctx, z)
        return max(-tc, min(tc, z[0]))

    def kinetic_torque_nm(self, ctx: BitContext, omega_rad_s: float, z: State) -> float:
        return self._held_nm(ctx, z)

    def advance(self, ctx: BitContext, omega_new_rad_s: float, z: State, dt_s: float) -> State:
        tc = self.static_torque_nm(ctx, z)
        torque = self._held_nm(ctx, z)
        w0, w1 = ctx.omega_rad_s, omega_new_rad_s
        if w0 * w1 < 0.0:  # the ramp reverses: travel forward, then back (or vice versa)
            f = w0 / (w0 - w1)
            stretches = (0.5 * w0 * f * dt_s, 0.5 * w1 * (1.0 - f) * dt_s)
        else:
            stretches = (0.5 * (w0 + w1) * dt_s,)
        for dphi in stretches:
            if dphi == 0.0:
                continue
            target = math.copysign(tc, dphi)
            torque = target + (torque - target) * math.exp(-self.sigma0 * abs(dphi))
        return (torque,)
