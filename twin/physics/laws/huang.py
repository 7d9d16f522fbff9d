"""Huang et al. (2018): cutting torque of a PDC bit plus Navarro-López contact friction."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import LAWS, Ranges, above
from twin.physics.laws._dry_friction import EXPONENTIAL, GAMMA, DryFrictionLaw


@LAWS.register("huang")
@dataclass(frozen=True, slots=True)
class Huang(DryFrictionLaw):
    """Huang et al. (2018), seed 002_09bf9b4a8236ce8f Eq. 10-12 (and Eq. 71-74):

        T_b = T_bc + T_fb,  T_bc = 1/2 * eps * Rbar^2 * n * d,  Rbar = 2/3 * R_b,

    with T_fb the Navarro-López friction of ``exp_decay`` (Eq. 5-8, exponential decay with
    gamma in s/rad, no viscous term). The cutting torque resists the motion while sliding
    (T_bc*sign(w)) and, at rest, the cutters bearing on the rock ledge add it to the holding
    torque: T_static = T_bc + mu_static*WOB*R_b, the limit of the sliding torque at w -> 0.
    The depth of cut d is a parameter, so T_bc does not scale with WOB.

    Defaults are seed 002's SNL fit for 5000 lb (Table 3.15, Eq. 73-74): eps = 2e8 Pa, n = 4,
    d = 7.11e-5 m, mu_sb = 0.001, mu_cb = 0.07, gamma_b = 0.04. That fit has mu_sb < mu_cb
    (friction rising with speed), so this law accepts either order: the static torque equals
    the sliding limit at rest either way.
    """

    mu_static: float = 0.001
    mu_kinetic: float = 0.07
    gamma: float = 0.04
    specific_energy_pa: float = 2e8
    blades: int = 4
    depth_of_cut_m: float = 7.11e-5
    band: float = 1e-4

    WEAKENING = False
    WOB_SCALED = False

    RANGES: ClassVar[Ranges] = {
        **DryFrictionLaw.RANGES,
        "gamma": above(0.0, 100.0, source=GAMMA),
        # intrinsic specific energy of rock: about 1e7 Pa (soft shale) to 1e9 Pa (hard
        # granite), seed 002 Table 3.15 fits 2e8 Pa
        "specific_energy_pa": above(0.0, 1e10, source="specific energy, Pa (seed 002: 2e8)"),
        "blades": above(0.0, 50.0, source="PDC blades (seed 002: 4)"),
        # a depth of cut per revolution beyond 0.1 m would take the bit's whole cutter out
        "depth_of_cut_m": above(0.0, 0.1, source="depth of cut, m (seed 002: 7.11e-5)"),
    }

    INVALID = (
        {"specific_energy_pa": 0.0},
        {"blades": 0},
        {"blades": 2.5},
        {"depth_of_cut_m": -1e-5},
        {"gamma": 0.0},
        {"mu_kinetic": -0.01},
    )

    def check(self) -> list[tuple[str, object, str]]:
        bad = DryFrictionLaw.check(self)
        if not (self.blades >= 1 and float(self.blades).is_integer()):
            bad.append(("blades", self.blades, "must be a whole number >= 1"))
        return bad

    SHAPE = EXPONENTIAL

    def shape_params(self) -> tuple[float, float]:
        return self.gamma, 0.0

    def cutting_params(self) -> tuple[float, float, float]:
        return self.specific_energy_pa, float(self.blades), self.depth_of_cut_m
