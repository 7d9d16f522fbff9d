"""Lobed bottom-hole profile: WOB (and with it TOB) modulated with the bit angle."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import EFFECTS, BitContext, EffectBase, KernelSpec, Range, Ranges, State


def lobed_wob_n(n: float, a: float, phase_rad: float, wob_n: float, phi_rad: float) -> float:
    """WOB = F_0 (1 + a sin(n phi + phase)) (seed 002 Eq. 26, class docstring)."""
    return wob_n * (1.0 + a * math.sin(n * phi_rad + phase_rad))


@EFFECTS.register("bit_lobes")
@dataclass(frozen=True, slots=True)
class BitLobes(EffectBase):
    """WOB = WOB_0 * (1 + a * sin(n * phi_bit + phase_rad)).

    Yigit and Christoforou's bit-rock forces, seed 002_09bf9b4a8236ce8f Eq. (26)-(28):
    WOB = F_0 + F_f sin(n phi) and TOB = (T_0 + T_f sin(n phi)) f(w), where n is the bit
    factor (three lobes for a tricone bit) and phi the bit angle; the lobes come from the
    sinusoidal bottom-hole surface s = s_0 sin(n phi) of Eq. (20)/(46) and of seed
    004_54ebcbd05eef0e09 Eq. (2). Here a = F_f / F_0; the torque follows through the bit-rock
    law, which scales with WOB, so T_f / T_0 = a as well.
    """

    n: int = 3
    a: float = 0.1
    phase_rad: float = 0.0

    RANGES: ClassVar[Ranges] = {
        "n": Range(1.0, 100.0, "lobes (seed 002: three for a tricone bit)"),
        "a": Range(0.0, 1.0, "WOB stays positive", hi_open=True, fit=(0.002, 0.9), log=True),
        "phase_rad": Range(-math.pi, math.pi, "an angle", fit=(-math.pi, math.pi)),
    }

    INVALID = ({"n": 0}, {"n": 2.5}, {"a": -0.1}, {"a": 1.0})

    def check(self) -> list[tuple[str, object, str]]:
        if not float(self.n).is_integer():
            return [("n", self.n, "must be a whole number of lobes")]
        return []

    def wob_n(self, ctx: BitContext, z: State) -> float:
        return lobed_wob_n(self.n, self.a, self.phase_rad, ctx.wob_n, ctx.phi_rad)

    def kernel_spec(self) -> KernelSpec:
        return KernelSpec("bit_lobes", (float(self.n), self.a, self.phase_rad))
