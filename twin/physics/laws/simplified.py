"""Simplified torque-on-bit curve of Knüppel et al. (2013): a smooth peak at speed k."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import (
    LAWS,
    MU,
    BitContext,
    KernelSpec,
    LawBase,
    Range,
    Ranges,
    State,
    above,
)


def kinetic_nm(mu: float, k: float, wob_n: float, radius_m: float, omega_rad_s: float) -> float:
    """T0 * 2*k*w / (w^2 + k^2), T0 = mu * WOB * R_b (class docstring)."""
    return mu * wob_n * radius_m * 2.0 * k * omega_rad_s / (omega_rad_s**2 + k**2)


@LAWS.register("simplified")
@dataclass(frozen=True, slots=True)
class Simplified(LawBase):
    """Seed 001_f77267d81116d73d, "Simplified torque on bit model":

        T(w) = T0 * 2*k*w / (w^2 + k^2),   T0 = mu * WOB * R_b.

    The seed gives the shape alone (peak 1 at w = k); here it is scaled like the friction
    laws, so ``mu`` is the peak friction coefficient, reached at ``k`` (rad/s), beyond which
    the torque falls as 2*k/w. The defaults put the peak at the ``coulomb`` static coefficient
    and near the 4.5 rpm (0.47 rad/s) of the field curve (seed 000). Smooth through zero: no
    stiction (static torque 0), the bit creeps under a small applied torque.
    """

    mu: float = 0.55
    k: float = 0.47

    RANGES: ClassVar[Ranges] = {
        "mu": Range(0.0, 2.0, MU, lo_open=True),
        # the speed of the peak: seed 000's field curve peaks at 0.47 rad/s; a peak beyond
        # 100 rad/s (950 rpm) lies beyond any drilling speed
        "k": above(0.0, 100.0, source="peak speed, rad/s (seed 000: 0.47)"),
    }

    INVALID = (
        {"mu": 0.0},
        {"mu": -0.5},
        {"k": 0.0},
        {"k": -1.0},
    )

    def static_torque_nm(self, ctx: BitContext, z: State) -> float:
        return 0.0

    def kinetic_torque_nm(self, ctx: BitContext, omega_rad_s: float, z: State) -> float:
        return kinetic_nm(self.mu, self.k, ctx.wob_n, ctx.radius_m, omega_rad_s)

    def kernel_spec(self) -> KernelSpec:
        return KernelSpec("simplified", (self.mu, self.k))
