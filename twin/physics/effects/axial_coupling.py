"""Axial motion of the bit coupled to its rotation through the depth of cut."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import (
    EFFECTS,
    BitContext,
    EffectBase,
    KernelSpec,
    Ranges,
    State,
    above,
    at_least,
)

# semi-implicit Euler on a damped oscillator is stable for h * |lambda| < 2; 0.5 keeps
# the frequency error near 1 %
_H_RATE = 0.5


def contact_ratio(
    damping_ns_m: float, cutting_n_m: float, eta: float, nu: float, omega_rad_s: float
) -> float:
    """W / W_0 = eps of the state (eta, nu) at bit speed ``omega_rad_s`` (class docstring)."""
    if eta <= 0.0:
        return 0.0
    c_k = damping_ns_m / (2.0 * math.pi * cutting_n_m)
    return max(0.0, (eta + c_k * nu) / (1.0 + c_k * max(omega_rad_s, 0.0)))


def advance_contact(
    mass_kg: float,
    stiffness_n_m: float,
    damping_ns_m: float,
    cutting_n_m: float,
    eta: float,
    nu: float,
    omega_new_rad_s: float,
    dt_s: float,
) -> tuple[float, float]:
    """(eta, nu) after a step of ``dt_s`` ending at ``omega_new_rad_s``: semi-implicit Euler
    in stable sub-steps (class docstring)."""
    w = max(omega_new_rad_s, 0.0)
    two_pi_kd = 2.0 * math.pi * cutting_n_m
    kappa = stiffness_n_m / two_pi_kd
    push = two_pi_kd / mass_kg
    rate = math.sqrt(stiffness_n_m / mass_kg) + kappa * w + damping_ns_m / mass_kg
    n_sub = max(1, math.ceil(dt_s * rate / _H_RATE))
    h = dt_s / n_sub
    for _ in range(n_sub):
        nu += h * push * (1.0 - contact_ratio(damping_ns_m, cutting_n_m, eta, nu, w))
        eta += h * kappa * (nu - w * contact_ratio(damping_ns_m, cutting_n_m, eta, nu, w))
    return eta, nu


@EFFECTS.register("axial_coupling")
@dataclass(frozen=True, slots=True)
class AxialCoupling(EffectBase):
    """Axial bit DOF on a rock that is cut away at a rate set by the bit speed.

    The bit (axial mass m) is pushed by the hook-load WOB W_0 (the WOB before this effect)
    and held by the rock through a contact spring and damper compressed by e:

        m v'  = W_0 - W,             W = k e + c e'  (0 without contact, e <= 0)
        e'    = v - ROP,             ROP = w+ * d / (2 pi),  d = W / K_d

    with v the bit's axial speed, w+ = max(w, 0) (cutters cut only forward) and d the depth
    of cut per revolution, proportional to the cutting force. Seed 002_09bf9b4a8236ce8f
    Eq. (19)-(22) (Christoforou and Yigit: WOB = k_c (x - s) with contact, DOC = 2 pi ROP /
    w, ROP rising with WOB and w) and seed 004_54ebcbd05eef0e09 Eq. (1), (9), (10) (WOB =
    k_c (x - s - integral ROP)) with the spring-damper contact of its Fig. 2; W = K_d d is the
    cutting force of Richard et al., seed 002 Eq. (38). Slowing the bit deepens the cut and
    raises WOB; at stick the rock stops receding.

    Parameters: m = mass_kg, k = stiffness_n_m, c = damping_ns_m (rock contact, seed 004
    Table C2, Hackensack Siltstone by default), K_d = cutting_n_m (WOB per metre of depth
    of cut per revolution). The mass defaults to the drill collars of seed 000 Table 1.
    With these the axial mode (about 37 Hz) lies far above stick-slip, which it follows
    quasi-statically, W = W_0 (1 - m w' / (2 pi K_d)), and shows mostly as WOB spikes when
    the bit stops or starts abruptly; a soft k and a large m (the string's first axial mode,
    near 0.2 Hz for 5 km of pipe) couple the axial motion with stick-slip itself.

    State z = (eta, nu) = (k e / W_0, 2 pi K_d v / W_0): the equations are linear in W_0, so
    in these units they do not depend on it, and the effect reports W = W_0 * eps with

        eps  = max(0, (eta + c nu / (2 pi K_d)) / (1 + c w+ / (2 pi K_d)))   (0 if eta <= 0)
        eta' = k / (2 pi K_d) * (nu - w+ eps),   nu' = 2 pi K_d / m * (1 - eps)

    Steady drilling is eps = 1, nu = w+; the start (1, 0) is the bit at rest on the rock.
    Since nu' is proportional to 1 - eps, the mean WOB over a window of length T is exactly
    W_0 (1 - m * delta_nu / (2 pi K_d T)), so W_0 in steady state.

    ``advance`` integrates with semi-implicit Euler (nu first, then eta with the new nu) in
    sub-steps h with h * (sqrt(k/m) + k w+ / (2 pi K_d) + c/m) <= 0.5, a bound on h * |lambda|
    for both eigenvalues of the contact dynamics; so it is stable for any simulator step.
    """

    state_size: ClassVar[int] = 2

    mass_kg: float = 4.0e4
    stiffness_n_m: float = 2.23e9
    damping_ns_m: float = 2.3e5
    cutting_n_m: float = 1.0e8

    RANGES: ClassVar[Ranges] = {
        # from the collars (seed 000 Table 1: 4e4 kg) to a whole 10 km string
        "mass_kg": above(0.0, 1e6, source="axial mass, kg (seed 000: 4e4)"),
        "stiffness_n_m": above(0.0, 1e12, source="rock contact, N/m (seed 004 Table C2)"),
        "damping_ns_m": at_least(0.0, 1e9, source="rock contact, N·s/m (seed 004 Table C2)"),
        "cutting_n_m": above(0.0, 1e12, source="N/m (seed 002 Eq. 38)", fit=(1e6, 1e10), log=True),
    }

    INVALID = (
        {"mass_kg": 0.0},
        {"stiffness_n_m": -1.0},
        {"damping_ns_m": -1.0},
        {"cutting_n_m": 0.0},
    )

    def initial_state(self) -> State:
        return (1.0, 0.0)

    def contact_ratio(self, z: State, omega_rad_s: float) -> float:
        """W / W_0 for state ``z`` at bit speed ``omega_rad_s``."""
        return contact_ratio(self.damping_ns_m, self.cutting_n_m, z[0], z[1], omega_rad_s)

    def wob_n(self, ctx: BitContext, z: State) -> float:
        return ctx.wob_n * self.contact_ratio(z, ctx.omega_rad_s)

    def advance(self, ctx: BitContext, omega_new_rad_s: float, z: State, dt_s: float) -> State:
        return advance_contact(*self._contact(), z[0], z[1], omega_new_rad_s, dt_s)

    def _contact(self) -> tuple[float, float, float, float]:
        return self.mass_kg, self.stiffness_n_m, self.damping_ns_m, self.cutting_n_m

    def kernel_spec(self) -> KernelSpec:
        return KernelSpec("axial_coupling", self._contact())
