"""Karnopp friction whose sliding coefficient decays hyperbolically with the bit speed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import LAWS, Ranges, above
from twin.physics.laws._dry_friction import DECAYING, GAMMA, DryFrictionLaw


@LAWS.register("decaying")
@dataclass(frozen=True, slots=True)
class Decaying(DryFrictionLaw):
    """Karnopp's model with a decaying friction term (seed 001_f77267d81116d73d, after
    Brett 1992):

        mu_b(w) = (mu_static - mu_kinetic) / (1 + gamma*|w|) + mu_kinetic,
        T = WOB * R_b * mu_b(w) * sign(w) sliding, |T| <= mu_static * WOB * R_b held at rest,

    speeds below ``band`` (D_v, rad/s) count as stick; ``gamma`` in s/rad. The seed gives no
    values: the coefficients are the ``coulomb`` defaults and gamma that of ``exp_decay``, so
    the laws differ only in the shape of the decay.
    """

    mu_static: float = 0.55
    mu_kinetic: float = 0.35
    gamma: float = 0.5
    band: float = 1e-4

    RANGES: ClassVar[Ranges] = {**DryFrictionLaw.RANGES, "gamma": above(0.0, 100.0, source=GAMMA)}

    INVALID = (
        {"gamma": 0.0},
        {"gamma": -1.0},
        {"mu_static": 0.2, "mu_kinetic": 0.3},
        {"mu_kinetic": -0.1},
        {"band": -1e-4},
    )

    SHAPE = DECAYING

    def shape_params(self) -> tuple[float, float]:
        return self.gamma, 0.0
