"""Shared form of the Karnopp dry-friction laws (coulomb, decaying, exp_decay, huang, stefanski).

Stick: the rock holds up to T_sb = mu_static * WOB * R_b (seed 001_f77267d81116d73d Eq. 8,
seed 002_09bf9b4a8236ce8f Eq. 5-6). Slip: T_fb = WOB * R_b * mu(w) * sign(w) with the Stribeck
form mu(w) = mu_kinetic + (mu_static - mu_kinetic) * g (seed 002 Eq. 7, seed 003_9ed0fe971ef462ea
Eq. 4-3), where the shape g is 1 at rest and 0 in fast sliding; each law supplies its g.
"""

from __future__ import annotations

from typing import ClassVar

from twin.physics.base import BAND, MU, BitContext, LawBase, Range, Ranges, State, sign

# The decay rate of the sliding coefficient, s/rad: seed 002 Tables 3.14-3.15 fit 0.04 ..
# 0.5; above 100 s/rad the coefficient drops within 0.01 rad/s, a step in all but name.
GAMMA = "decay rate, s/rad (seed 002 Tables 3.14-3.15: 0.04 .. 0.5)"


class DryFrictionLaw(LawBase):
    """Karnopp stick band plus a speed-dependent friction coefficient; subclasses are frozen
    dataclasses with the fields ``mu_static``, ``mu_kinetic`` and ``band`` (D_v, rad/s)."""

    mu_static: float
    mu_kinetic: float
    band: float

    # A velocity-weakening law must not let the sliding coefficient exceed the static one.
    WEAKENING: ClassVar[bool] = True
    RANGES: ClassVar[Ranges] = {
        "mu_static": Range(0.0, 2.0, MU, lo_open=True),
        "mu_kinetic": Range(0.0, 2.0, MU, lo_open=True),
        "band": BAND,
    }

    def shape(self, ctx: BitContext, omega_rad_s: float) -> float:
        """Stribeck shape g (1 at rest, 0 in fast sliding); plain Coulomb friction by default."""
        return 0.0

    def check(self) -> list[tuple[str, object, str]]:
        bad: list[tuple[str, object, str]] = []
        if self.WEAKENING and self.mu_static < self.mu_kinetic:
            bad.append(("mu_static", self.mu_static, f"must be >= mu_kinetic {self.mu_kinetic}"))
        return bad

    @property
    def stick_band_rad_s(self) -> float:  # type: ignore[override]
        return self.band

    def static_torque_nm(self, ctx: BitContext, z: State) -> float:
        return self.mu_static * ctx.wob_n * ctx.radius_m

    def kinetic_torque_nm(self, ctx: BitContext, omega_rad_s: float, z: State) -> float:
        mu = self.mu_kinetic + (self.mu_static - self.mu_kinetic) * self.shape(ctx, omega_rad_s)
        return mu * ctx.wob_n * ctx.radius_m * sign(omega_rad_s)
