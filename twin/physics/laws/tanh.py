"""Smooth reversible tanh bit-rock curve (Ritto, Sampaio and co-workers)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from replay.units import NM_PER_KLBF_FT, RAD_S_PER_RPM
from twin.physics.base import (
    LAWS,
    BitContext,
    KernelSpec,
    LawBase,
    Ranges,
    State,
    above,
    at_least,
    sign,
)


def tanh_rational(
    omega_rad_s: float,
    b1: float,
    b2: float,
    b3: float,
    b4: float = 1.0,
    b5: float = 2.0,
    gain: float = 1.0,
) -> float:
    """tanh(b1*w) + gain * b2*|w|^b4*sign(w) / (1 + b3*|w|^b5): seed 002 Eq. 44 without b0."""
    x = abs(omega_rad_s)
    return math.tanh(b1 * omega_rad_s) + gain * b2 * x**b4 * sign(omega_rad_s) / (1.0 + b3 * x**b5)


def kinetic_nm(
    b0: float, b1: float, b2: float, b3: float, wob_ref: float, wob_n: float, omega_rad_s: float
) -> float:
    """Eq. 7 scaled by WOB (class docstring)."""
    return b0 * wob_n / wob_ref * tanh_rational(omega_rad_s, b1, b2, b3)


@LAWS.register("tanh")
@dataclass(frozen=True, slots=True)
class Tanh(LawBase):
    """Seed 000_51bd42a042b0634d Eq. 7 (model number 2), seed 002_09bf9b4a8236ce8f Eq. 13/43:

        TOB = b0 * (WOB / wob_ref) * [tanh(b1*w) + b2*w / (1 + b3*w^2)],   w in rad/s,

    b0 in N·m at wob_ref, b1, b2 in s/rad, b3 in s^2/rad^2. Seed 000 writes it in klbf.ft and
    rpm (TOB = 1.36*b0*(...) kN·m, D in rpm) with b0 = 4.17 klbf.ft, b1 = 0.05 /rpm,
    b2 = 0.92 /rpm, b3 = 0.05 /rpm^2 at WOB_ref = 244.2 kN; in SI b0 = 4.17*1355.82 N·m =
    5654 N·m, b1 = 0.05/(2*pi/60) = 0.4775 s/rad, b2 = 8.785 s/rad, b3 = 0.05/(2*pi/60)^2 =
    4.559 s^2/rad^2: peak 12.9 kN·m at 4.5 rpm. WOB scales the curve as in Eq. 43 (mu*WOB).

    The curve vanishes at rest, so the law has no stiction (static torque 0): a bit under
    it never sticks, it creeps at the speed where the curve meets the applied torque, which
    is how the seed uses it (a smooth, reversible law).
    """

    b0: float = 4.17 * NM_PER_KLBF_FT
    b1: float = 0.05 / RAD_S_PER_RPM
    b2: float = 0.92 / RAD_S_PER_RPM
    b3: float = 0.05 / RAD_S_PER_RPM**2
    wob_ref: float = 244.2e3

    RANGES: ClassVar[Ranges] = {
        # the largest top drives deliver about 150 kft.lbf (2e5 N·m)
        "b0": above(0.0, 2e5, source="N·m at wob_ref (seed 000: 5654)"),
        "b1": above(0.0, 1e3, source="s/rad (seed 000: 0.4775)"),
        "b2": at_least(0.0, 1e3, source="s/rad (seed 000: 8.785)"),
        "b3": above(0.0, 1e4, source="s^2/rad^2 (seed 000: 4.559)"),
        "wob_ref": above(0.0, 4e6, source="reference WOB, N (seed 000: 244.2e3)"),
    }

    INVALID = (
        {"b0": 0.0},
        {"b1": -0.5},
        {"b2": -1.0},
        {"b3": 0.0},
        {"wob_ref": 0.0},
    )

    def static_torque_nm(self, ctx: BitContext, z: State) -> float:
        return 0.0

    def kinetic_torque_nm(self, ctx: BitContext, omega_rad_s: float, z: State) -> float:
        return kinetic_nm(self.b0, self.b1, self.b2, self.b3, self.wob_ref, ctx.wob_n, omega_rad_s)

    def kernel_spec(self) -> KernelSpec:
        return KernelSpec("tanh", (self.b0, self.b1, self.b2, self.b3, self.wob_ref))
