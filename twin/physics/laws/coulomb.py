"""Static/kinetic (Coulomb) friction at the bit with a Karnopp stick band."""

from __future__ import annotations

from dataclasses import dataclass

from twin.physics.base import LAWS
from twin.physics.laws._dry_friction import DryFrictionLaw


@LAWS.register("coulomb")
@dataclass(frozen=True, slots=True)
class Coulomb(DryFrictionLaw):
    """Stiction plus Coulomb friction, Karnopp form (seed 001_f77267d81116d73d Eq. 8 and
    "Dry friction plus Karnopp's model").

    T_sb = mu_static * WOB * R_b (held at rest), T_cb = mu_kinetic * WOB * R_b * sign(w);
    speeds below ``band`` (D_v, rad/s) count as stick.
    """

    mu_static: float = 0.55
    mu_kinetic: float = 0.35
    band: float = 1e-4

    INVALID = (
        {"mu_static": -0.1},
        {"mu_kinetic": 0.0},
        {"mu_static": 0.3, "mu_kinetic": 0.5},
        {"band": 0.0},
    )
