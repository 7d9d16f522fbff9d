"""Shared form of the Karnopp dry-friction laws (coulomb, decaying, exp_decay, huang, stefanski).

Stick: the rock holds up to T_sb = mu_static * WOB * R_b (seed 001_f77267d81116d73d Eq. 8,
seed 002_09bf9b4a8236ce8f Eq. 5-6). Slip: T_fb = WOB * R_b * mu(w) * sign(w) with the Stribeck
form mu(w) = mu_kinetic + (mu_static - mu_kinetic) * g (seed 002 Eq. 7, seed 003_9ed0fe971ef462ea
Eq. 4-3), where the shape g is 1 at rest and 0 in fast sliding; each law supplies its g.
"""

from __future__ import annotations

import math
from typing import ClassVar

from twin.physics.base import BAND, MU, BitContext, KernelSpec, LawBase, Range, Ranges, State, sign

# The decay rate of the sliding coefficient, s/rad: seed 002 Tables 3.14-3.15 fit 0.04 ..
# 0.5; above 100 s/rad the coefficient drops within 0.01 rad/s, a step in all but name.
GAMMA = "decay rate, s/rad (seed 002 Tables 3.14-3.15: 0.04 .. 0.5)"

# The Stribeck shapes g, by number (the compiled simulator picks one by it).
COULOMB, DECAYING, EXPONENTIAL, STEFANSKI = 0, 1, 2, 3


def shape_g(kind: int, p1: float, p2: float, omega_rad_s: float, alpha_rad_s2: float) -> float:
    """g of each law: 0 (Coulomb); 1 / (1 + p1 |w|) (decaying); exp(-p1 |w|) (exponential);
    exp(-p1 |w| / (|a| + p2)) sign(w a) (Stefanski, seed 003 Eq. 4-6). The laws' docstrings
    give the sources."""
    if kind == DECAYING:
        return 1.0 / (1.0 + p1 * abs(omega_rad_s))
    if kind == EXPONENTIAL:
        return math.exp(-p1 * abs(omega_rad_s))
    if kind == STEFANSKI:
        decay = math.exp(-p1 * abs(omega_rad_s) / (abs(alpha_rad_s2) + p2))
        return decay * sign(omega_rad_s * alpha_rad_s2)
    return 0.0


def cutting_nm(
    specific_energy_pa: float, blades: float, depth_of_cut_m: float, radius_m: float
) -> float:
    """Cutting torque T_bc = 1/2 eps Rbar^2 n d, Rbar = 2/3 R_b (seed 002 Eq. 10-12)."""
    r_eq = 2.0 / 3.0 * radius_m
    return 0.5 * specific_energy_pa * r_eq**2 * blades * depth_of_cut_m


def static_nm(mu_static: float, cut_nm: float, wob_n: float, radius_m: float) -> float:
    """Holding torque at rest: T_bc + mu_static WOB R_b."""
    return cut_nm + mu_static * wob_n * radius_m


def kinetic_nm(
    mu_static: float,
    mu_kinetic: float,
    g: float,
    cut_nm: float,
    c_b: float,
    wob_n: float,
    radius_m: float,
    omega_rad_s: float,
) -> float:
    """Sliding torque T_bc sign(w) + WOB R_b mu(w) sign(w) + c_b w."""
    mu = mu_kinetic + (mu_static - mu_kinetic) * g
    s = sign(omega_rad_s)
    return cut_nm * s + mu * wob_n * radius_m * s + c_b * omega_rad_s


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

    # the law's shape g (``shape_g``) and its two parameters; plain Coulomb friction here
    SHAPE: ClassVar[int] = COULOMB

    def shape_params(self) -> tuple[float, float]:
        return 0.0, 0.0

    def cutting_params(self) -> tuple[float, float, float]:
        """(specific energy Pa, blades, depth of cut m) of a cutting term; none by default."""
        return 0.0, 0.0, 0.0

    def viscous_nms_rad(self) -> float:
        """Viscous bit damping c_b; none by default."""
        return 0.0

    def shape(self, ctx: BitContext, omega_rad_s: float) -> float:
        """Stribeck shape g (1 at rest, 0 in fast sliding)."""
        p1, p2 = self.shape_params()
        return shape_g(self.SHAPE, p1, p2, omega_rad_s, ctx.alpha_rad_s2)

    def cutting_torque_nm(self, ctx: BitContext) -> float:
        return cutting_nm(*self.cutting_params(), ctx.radius_m)

    def check(self) -> list[tuple[str, object, str]]:
        bad: list[tuple[str, object, str]] = []
        if self.WEAKENING and self.mu_static < self.mu_kinetic:
            bad.append(("mu_static", self.mu_static, f"must be >= mu_kinetic {self.mu_kinetic}"))
        return bad

    @property
    def stick_band_rad_s(self) -> float:  # type: ignore[override]
        return self.band

    def static_torque_nm(self, ctx: BitContext, z: State) -> float:
        return static_nm(self.mu_static, self.cutting_torque_nm(ctx), ctx.wob_n, ctx.radius_m)

    def kinetic_torque_nm(self, ctx: BitContext, omega_rad_s: float, z: State) -> float:
        return kinetic_nm(
            self.mu_static,
            self.mu_kinetic,
            self.shape(ctx, omega_rad_s),
            self.cutting_torque_nm(ctx),
            self.viscous_nms_rad(),
            ctx.wob_n,
            ctx.radius_m,
            omega_rad_s,
        )

    def kernel_spec(self) -> KernelSpec:
        params = (self.mu_static, self.mu_kinetic, float(self.SHAPE), *self.shape_params())
        return KernelSpec("dry", (*params, *self.cutting_params(), self.viscous_nms_rad()))
