"""Navarro-López friction: Karnopp stick plus an exponentially decaying sliding coefficient."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import LAWS, Ranges, above, at_least
from twin.physics.laws._dry_friction import EXPONENTIAL, GAMMA, DryFrictionLaw


@LAWS.register("exp_decay")
@dataclass(frozen=True, slots=True)
class ExpDecay(DryFrictionLaw):
    """Navarro-López and Cortés (2007), seed 002_09bf9b4a8236ce8f Eq. 4-9 (and seed
    001_f77267d81116d73d, "Karnopp's model with an exponential decaying friction term"):

        TOB = c_b*w + T_fb,  T_sb = mu_static * WOB * R_b held at rest (|w| < D_v),
        T_fb = WOB * R_b * mu_b(w) * sign(w),
        mu_b(w) = mu_kinetic + (mu_static - mu_kinetic) * exp(-gamma*|w|).

    Seed 002 prints the exponent as -gamma_b/(v_f*|w|), which would make friction *rise* from
    mu_cb at rest to mu_sb in fast sliding, against its own text ("velocity decaying function")
    and seed 001; the decaying reading exp(-gamma_b*|w|/v_f) is used, with v_f = 1 rad/s
    folded into ``gamma`` (s/rad). ``c_b`` (N·m·s/rad) is the viscous bit damping T_ab
    (seed 002 used 0.01 at the SNL rig; default 0: the friction alone). gamma = 0.5 s/rad is
    seed 002 Table 3.14 (1500 lb); the coefficients are the ``coulomb`` defaults (Table 3.14's
    SNL fit, mu_sb = 0.5 and mu_cb = 0.014, describes a nearly frictionless slide).
    """

    mu_static: float = 0.55
    mu_kinetic: float = 0.35
    gamma: float = 0.5
    c_b: float = 0.0
    band: float = 1e-4

    # The viscous term does not scale with WOB.
    WOB_SCALED = False

    RANGES: ClassVar[Ranges] = {
        **DryFrictionLaw.RANGES,
        "gamma": above(0.0, 100.0, source=GAMMA),
        # seed 002 used 0.01 N·m·s/rad at the lab rig; the pipe's torsional impedance
        # (about 465 N·m·s/rad, seed 000) bounds what a bit can absorb by orders of magnitude
        "c_b": at_least(0.0, 1e5, source="viscous bit damping, N·m·s/rad (seed 002: 0.01)"),
    }

    INVALID = (
        {"gamma": 0.0},
        {"c_b": -0.01},
        {"mu_static": 0.3, "mu_kinetic": 0.4},
        {"mu_static": 0.0},
        {"band": 0.0},
    )

    SHAPE = EXPONENTIAL

    def shape_params(self) -> tuple[float, float]:
        return self.gamma, 0.0

    def viscous_nms_rad(self) -> float:
        return self.c_b
