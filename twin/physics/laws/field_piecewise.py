"""Field-identified piecewise bit-rock curve of a 5200 m well (linear, linear, cubic in rpm)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from replay.units import NM_PER_KLBF_FT, RAD_S_PER_RPM
from twin.physics.base import LAWS, BitContext, KernelSpec, LawBase, Ranges, State, above, sign

# Seed 000 Eq. 5, TOB in klbf.ft and DRPM in rev/min. The seed lists a6 twice; the second,
# the cubic coefficient, is a7.
A0, A1 = 7.7, 0.63
A2, A3 = 10.80, -0.37
A4, A5, A6, A7 = 8.39, -6.8e-2, 4.5e-4, -1.0e-6
KNEE1_RPM, KNEE2_RPM, FIT_END_RPM = 3.5, 8.0, 240.0


def curve_klbf_ft(drpm: float) -> float:
    """Eq. 5 at r = 1 for a bit speed ``drpm`` >= 0 (rev/min), held constant above the fit."""
    d = min(drpm, FIT_END_RPM)
    if d <= KNEE1_RPM:
        return A0 + A1 * d
    if d <= KNEE2_RPM:
        return A2 + A3 * d
    return A4 + d * (A5 + d * (A6 + d * A7))


def static_nm(scale: float, wob_ref: float, wob_n: float) -> float:
    """Breakaway torque: the curve at rest, scaled by WOB (class docstring)."""
    return scale * wob_n / wob_ref * NM_PER_KLBF_FT * A0


def kinetic_nm(scale: float, wob_ref: float, wob_n: float, omega_rad_s: float) -> float:
    """Sliding torque of Eq. 5 at bit speed ``omega_rad_s`` (class docstring)."""
    drpm = abs(omega_rad_s) / RAD_S_PER_RPM
    return scale * wob_n / wob_ref * NM_PER_KLBF_FT * curve_klbf_ft(drpm) * sign(omega_rad_s)


@LAWS.register("field_piecewise")
@dataclass(frozen=True, slots=True)
class FieldPiecewise(LawBase):
    """Seed 000_51bd42a042b0634d Eq. 5 (model number 1), identified on 50 Hz downhole data:

        TOB = scale * r * P(DRPM) * NM_PER_KLBF_FT,  r = WOB / wob_ref,  DRPM = |w| in rpm,
        P = a0 + a1*D on [0, 3.5], a2 + a3*D on (3.5, 8], a4 + a5*D + a6*D^2 + a7*D^3 above,

    a0..a7 = 7.7, 0.63, 10.80, -0.37, 8.39, -6.8e-2, 4.5e-4, -1.0e-6 (klbf.ft), times sign(w).
    The seed converts with 1.36 kN·m per klbf.ft; the exact 1.3558 is used. The cubic is
    fitted only up to 240 rpm and turns negative near 320 rpm, so the curve is held at its
    240 rpm value above. Static (breakaway) torque = scale * r * a0, the curve at rest.
    As printed, the first two pieces do not meet at 3.5 rpm (9.905 vs 9.505 klbf.ft); the
    seed's 9.9 kN·m at rest suggests a0 = 7.3, but the printed a0 is kept.
    ``scale`` multiplies the whole curve (1 = the field fit).
    """

    wob_ref: float = 244.2e3
    scale: float = 1.0

    RANGES: ClassVar[Ranges] = {
        "wob_ref": above(0.0, 4e6, source="reference WOB, N (seed 000: 244.2e3)"),
        "scale": above(0.0, 100.0, source="factor on the field curve (seed 000: 1)"),
    }

    INVALID = (
        {"wob_ref": 0.0},
        {"wob_ref": -244.2e3},
        {"scale": 0.0},
        {"scale": -1.0},
    )

    def static_torque_nm(self, ctx: BitContext, z: State) -> float:
        return static_nm(self.scale, self.wob_ref, ctx.wob_n)

    def kinetic_torque_nm(self, ctx: BitContext, omega_rad_s: float, z: State) -> float:
        return kinetic_nm(self.scale, self.wob_ref, ctx.wob_n, omega_rad_s)

    def kernel_spec(self) -> KernelSpec:
        return KernelSpec("field_piecewise", (self.scale, self.wob_ref))
