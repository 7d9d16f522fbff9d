"""Real et al. (2018) bit-rock curve with an acceleration-driven hysteresis term (UFRJ rig)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import (
    BAND,
    LAWS,
    MU,
    BitContext,
    LawBase,
    Range,
    Ranges,
    State,
    above,
    at_least,
    sign,
)
from twin.physics.laws.tanh import tanh_rational


@LAWS.register("real_hysteresis")
@dataclass(frozen=True, slots=True)
class RealHysteresis(LawBase):
    """Real et al. (2018), seed 002_09bf9b4a8236ce8f Eq. 44-45:

        TOB = b0 * [tanh(b1*w) + b2*|w|^b4*sign(w) / (1 + b3*|w|^b5) * (1 + H)],
        b0 = R_b * mu * WOB,   H = beta1 * tanh(beta2 * a) * sign(w),

    w in rad/s, a = ctx.alpha_rad_s2 (rad/s^2): accelerating away from rest raises the
    rational term by up to (1 + beta1), slowing down lowers it by up to (1 - beta1), which
    opens the forward/backward loop. |beta1| < 1 keeps 1 + H > 0; b3 > 0 and b5 >= b4 keep
    the curve bounded in speed. The seed gives no values: the defaults are a least-squares
    fit to the UFRJ run in shared/data/ufrj (Real et al. 2018 rig; TOB 0.5-4 N·m at WOB
    340-740 N) with R_b = 0.091 m, speeds above 0.3 rad/s, rounded.

    The curve vanishes at rest, but with b4 ~ 0.02 it rises almost vertically; the rock holds
    at rest what the law gives at the edge of the stick band accelerating away (H = beta1),
    so the Karnopp form is continuous there. The UFRJ stick phases hold up to ~4 N·m, more
    than this breakaway torque: this law alone does not reproduce them.
    """

    mu: float = 0.0097
    b1: float = 2.1
    b2: float = 4.2
    b3: float = 0.0039
    b4: float = 0.023
    b5: float = 2.05
    beta1: float = 0.033
    beta2: float = 0.38
    band: float = 1e-4

    # the curve's coefficients (seed 002 Eq. 44-45, UFRJ fit); the bounds are the shapes a
    # bounded, monotone-ish curve can take, far beyond the fit
    RANGES: ClassVar[Ranges] = {
        "mu": Range(0.0, 2.0, MU, lo_open=True),
        "b1": above(0.0, 1e4, source="s/rad (UFRJ fit: 2.1)"),
        "b2": at_least(0.0, 1e4, source="UFRJ fit: 4.2"),
        "b3": above(0.0, 1e4, source="UFRJ fit: 0.0039"),
        "b4": above(0.0, 10.0, source="exponent (UFRJ fit: 0.023)"),
        "b5": above(0.0, 10.0, source="exponent (UFRJ fit: 2.05)"),
        "beta1": Range(-1.0, 1.0, "1 + H > 0 (seed 002 Eq. 45)", lo_open=True, hi_open=True),
        "beta2": at_least(0.0, 1e3, source="s^2/rad (UFRJ fit: 0.38)"),
        "band": BAND,
    }

    INVALID = (
        {"mu": 0.0},
        {"b1": 0.0},
        {"b3": 0.0},
        {"b4": 0.0},
        {"b4": 2.5, "b5": 2.0},
        {"beta1": 1.0},
        {"beta1": -1.2},
        {"beta2": -0.1},
        {"b2": -1.0},
    )

    def check(self) -> list[tuple[str, object, str]]:
        if self.b5 < self.b4:
            return [("b5", self.b5, f"must be >= b4 {self.b4} (bounded curve)")]
        return []

    @property
    def stick_band_rad_s(self) -> float:  # type: ignore[override]
        return self.band

    def _curve(self, omega_rad_s: float, gain: float) -> float:
        return tanh_rational(omega_rad_s, self.b1, self.b2, self.b3, self.b4, self.b5, gain)

    def static_torque_nm(self, ctx: BitContext, z: State) -> float:
        b0 = ctx.radius_m * self.mu * ctx.wob_n
        return b0 * self._curve(self.band, 1.0 + self.beta1)

    def kinetic_torque_nm(self, ctx: BitContext, omega_rad_s: float, z: State) -> float:
        b0 = ctx.radius_m * self.mu * ctx.wob_n
        h = self.beta1 * math.tanh(self.beta2 * ctx.alpha_rad_s2) * sign(omega_rad_s)
        return b0 * self._curve(omega_rad_s, 1.0 + h)
