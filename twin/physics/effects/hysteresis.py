"""Acceleration-dependent torque on bit: different branches when speeding up and slowing down."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import (
    EFFECTS,
    BitContext,
    EffectBase,
    KernelSpec,
    Range,
    Ranges,
    State,
    above,
    sign,
)


def hysteretic_kinetic_nm(
    beta1: float,
    beta2: float,
    tau_s: float,
    a_f: float,
    omega_start_rad_s: float,
    omega_rad_s: float,
    kinetic_nm: float,
) -> float:
    """T_kinetic (1 + beta1 tanh(beta2 a) sign(w)), a = a_f + (w - w_start) / tau_s, the
    filtered acceleration at the end of the step (class docstring)."""
    a = a_f + (omega_rad_s - omega_start_rad_s) / tau_s
    return kinetic_nm * (1.0 + beta1 * math.tanh(beta2 * a) * sign(omega_rad_s))


def filtered_acceleration(tau_s: float, a_f: float, alpha_rad_s2: float, dt_s: float) -> float:
    """a_f after a step of ``dt_s`` whose acceleration was ``alpha_rad_s2`` (exact first-order
    filter over tau_s)."""
    keep = math.exp(-dt_s / tau_s)
    return alpha_rad_s2 + (a_f - alpha_rad_s2) * keep


@EFFECTS.register("hysteresis")
@dataclass(frozen=True, slots=True)
class Hysteresis(EffectBase):
    """Hysteretic bit torque of Real et al. (2018), seed 002_09bf9b4a8236ce8f Eq. (44)-(45):

    T_kinetic *= 1 + H,   H = beta1 * tanh(beta2 * a) * sign(w)

    with a the bit acceleration (rad/s^2). The torque is higher while the bit speeds up than
    while it slows down at the same speed, which opens the hysteresis loops seen in the
    TOB-speed plane of the UFRJ rig (the data set of Real et al.). beta1 in [0, 1) keeps the
    torque resisting; beta2 (s^2/rad) sets how sharply the branch switches. The static torque
    is unchanged.

    A torque that follows the acceleration acts like an added inertia of up to beta1 * beta2
    * |T|, often many times the bit node's, so an acceleration taken from the previous step
    would flip the branch every step. Here a is the bit acceleration low-passed over tau_s,
    the state z = (a_f,): a_f follows the acceleration of each step (ctx.alpha_rad_s2 in
    ``advance``, exact first-order filter), and the torque of a step uses
    a = a_f + (w - w_start) / tau_s, the filter's value at the end of the step. That slope in
    the bit speed lets the simulator treat the term semi-implicitly, which keeps it smooth
    whatever that added inertia; only switches far sharper than the filter (beta2 * tau_s
    well above 0.1 s^3/rad) still flip now and then at the top of a slip.
    """

    state_size: ClassVar[int] = 1

    beta1: float = 0.2
    beta2: float = 1.0
    tau_s: float = 0.02

    RANGES: ClassVar[Ranges] = {
        "beta1": Range(
            0.0,
            1.0,
            "torque keeps resisting (seed 002 Eq. 45)",
            hi_open=True,
            fit=(0.002, 0.95),
            log=True,
        ),
        "beta2": above(0.0, 1e4, source="s^2/rad (seed 002 Eq. 45)", fit=(0.01, 100.0), log=True),
        # a filter slower than 10 s would smooth away every stick-slip cycle
        "tau_s": above(0.0, 10.0, source="acceleration filter, s"),
    }

    INVALID = ({"beta1": -0.1}, {"beta1": 1.0}, {"beta2": 0.0}, {"beta2": -2.0}, {"tau_s": 0.0})

    def initial_state(self) -> State:
        return (0.0,)

    def kinetic_torque_nm(
        self, ctx: BitContext, omega_rad_s: float, kinetic_nm: float, z: State
    ) -> float:
        return hysteretic_kinetic_nm(
            self.beta1, self.beta2, self.tau_s, z[0], ctx.omega_rad_s, omega_rad_s, kinetic_nm
        )

    def advance(self, ctx: BitContext, omega_new_rad_s: float, z: State, dt_s: float) -> State:
        return (filtered_acceleration(self.tau_s, z[0], ctx.alpha_rad_s2, dt_s),)

    def kernel_spec(self) -> KernelSpec:
        return KernelSpec("hysteresis", (self.beta1, self.beta2, self.tau_s))
