"""Stefanski et al. (2003): Stribeck friction whose shape depends on speed and acceleration."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import LAWS, Ranges, above
from twin.physics.laws._dry_friction import STEFANSKI, DryFrictionLaw


@LAWS.register("stefanski")
@dataclass(frozen=True, slots=True)
class Stefanski(DryFrictionLaw):
    """Stefanski et al. friction, seed 003_9ed0fe971ef462ea Eq. 4-3 with g of Eq. 4-6:

        T = WOB * R_b * [mu_kinetic + (mu_static - mu_kinetic) * g(w, a)] * sign(w),
        g(w, a) = exp(-alpha1*|w| / (|a| + alpha2)) * sign(w*a),

    a = ctx.alpha_rad_s2 the bit acceleration. Accelerating, friction falls from mu_static
    towards mu_kinetic; decelerating it lies below mu_kinetic (the hysteresis loop; it may
    change sign near rest when mu_static > 2*mu_kinetic, as in the seed's fit). The seed's
    tanh(w/v_t) regularisation is not needed: stick is exact, holding up to mu_static*WOB*R_b
    while |w| < ``band``. alpha1 (1/s) and alpha2 (rad/s^2) = 33.64 are seed 003 Table 4.1;
    mu_static/mu_kinetic = 0.55/0.15 keeps that table's T_S/T_C = 3.6 (its pin radius is not
    given, so its coefficients cannot be recovered).
    """

    mu_static: float = 0.55
    mu_kinetic: float = 0.15
    alpha1: float = 33.64
    alpha2: float = 33.64
    band: float = 1e-4

    RANGES: ClassVar[Ranges] = {
        **DryFrictionLaw.RANGES,
        "alpha1": above(0.0, 1e4, source="1/s (seed 003 Table 4.1: 33.64)"),
        "alpha2": above(0.0, 1e4, source="rad/s^2 (seed 003 Table 4.1: 33.64)"),
    }

    INVALID = (
        {"alpha1": 0.0},
        {"alpha2": 0.0},
        {"alpha2": -5.0},
        {"mu_static": 0.1, "mu_kinetic": 0.15},
        {"mu_kinetic": 0.0},
    )

    SHAPE = STEFANSKI

    def shape_params(self) -> tuple[float, float]:
        return self.alpha1, self.alpha2
