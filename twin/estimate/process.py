"""Process and measurement model of the filter: the real-time Stepper of the physics core
on a coarse lumping of the rig, augmented with a bit-torque scale and offset.

Augmented state ``[x, s, b]``: ``x`` the linear string state of ``twin.sim.linear``
(dynamic node speeds, element twists, PI integral), ``s`` a dimensionless scale of the
model's bit torque and ``b`` an additive bit torque (N·m); both are random walks that
absorb what the law gets wrong (an unknown WOB at the bit, a friction coefficient, a bias):

    TOB = s * T_model(w, WOB) + b * sign(w)     (slip)
    T_static = max(s * T_static,model + b, 0)   (stick)

The mean moves with the nonlinear ``Stepper.step`` (stick phases held exactly). The
covariance moves with the step's Jacobian: the linear part is exact (``Ad``); the bit
torque of the step depends on the state only through the free bit-speed prediction
``w_free = Ad[bit] x``, the bit speed at the start ``w0`` and ``(s, b)``, so

    F = [[Ad + g_tob (dT/dw_free Ad[bit] + dT/dw0 e_bit),  g_tob dT/ds,  g_tob dT/db],
         [0, 1, 0], [0, 0, 1]],

with the four partial derivatives taken by one-sided finite differences over the Stepper
(four extra bit-torque evaluations, ``Stepper.bit_torque``, per slipping step, none of
them a free prediction: w_free is perturbed directly, and w0, s and b leave it unchanged;
the one in w_free reuses the law's evaluation at the step's start, ``Stepper.bit_law``;
torques of distributed effects are held in the Jacobian). A held bit's torque is the hold torque
w_free / b, so a step that ends in stick has dT/dw_free = 1/b and no other dependence (no
extra evaluations).

Measurements are linear in ``x`` given the top input ``u``: ``z = h_x . x + h_u u``
(top speed, surface torque, motor torque, bit speed, downhole torque), built from the
same maps as ``twin.sim.simulator._result``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from replay.channels import MOTOR_TORQUE, SETPOINT, TOP_SPEED
from twin.estimate import EstimationError
from twin.physics.base import BitContext, EffectBase, State
from twin.physics.model import Model
from twin.rig import LumpedChain, chain_from_dict
from twin.sim.linear import KINEMATIC, TORQUE
from twin.sim.simulator import Stepper, StringState

N_AUG = 2  # scale, offset
DEFAULT_ELEMENT_LENGTH_M = 400.0


@dataclass(frozen=True)
class BitTorqueCorrection(EffectBase):
    """Estimated correction of the bit torque, TOB = s T + b sign(w) (state z = (s, b)).

    Used only inside the filter: the state is set from the augmented filter state before
    every step and never changes within one.
    """

    name: ClassVar[str] = "estimated_bit_torque"
    state_size: ClassVar[int] = 2

    def initial_state(self) -> State:
        return (1.0, 0.0)

    def static_torque_nm(self, ctx: BitContext, static_nm: float, z: State) -> float:
        return max(z[0] * static_nm + z[1], 0.0)

    def kinetic_torque_nm(
        self, ctx: BitContext, omega_rad_s: float, kinetic_nm: float, z: State
    ) -> float:
        return z[0] * kinetic_nm + math.copysign(z[1], omega_rad_s)

    def advance(self, ctx: BitContext, omega_new_rad_s: float, z: State, dt_s: float) -> State:
        return z


def coarse_chain(chain: LumpedChain, element_length_m: float) -> LumpedChain:
    """The rig re-lumped with longer elements (geometry rigs); lumped rigs stay as they are."""
    d = chain.description
    if "lumped" in d or "discretization" not in d:
        return chain
    if not element_length_m > 0:
        raise EstimationError(f"element length must be > 0 m, got {element_length_m!r}")
    d2 = copy.deepcopy(d)
    d2["discretization"]["element_length"] = float(element_length_m)
    return chain_from_dict(d2, f"{chain.name} (lumped at {element_length_m:g} m)")


@dataclass(frozen=True)
class Channel:
    """One measured quantity: z = h_x . x + h_u u (SI)."""

    name: str
    h_x: np.ndarray
    h_u: float


class ProcessModel:
    """One model on one (coarse) rig at a fixed step, with the filter's augmentation."""

    def __init__(self, chain: LumpedChain, model: Model, dt_s: float) -> None:
        self.chain = chain
        self.model = model
        self.dt_s = dt_s
        self.stepper = Stepper(chain, model.with_effect(BitTorqueCorrection()), dt_s)
        lin = self.stepper.lin
        self.lin = lin
        self.n_x = lin.n_states
        self.n = self.n_x + N_AUG
        self.i_scale = self.n_x
        self.i_offset = self.n_x + 1
        self.bit_index = lin.bit_index
        self._i_corr = len(self.stepper.effects) - 1
        disc = self.stepper.disc
        self._ad_bit = disc.ad[lin.bit_index].copy()
        # F = F_linear + g_tob grad^T (module doc), g_tob zero on the augmented rows; a
        # column, so the outer product is one broadcast multiplication
        self._g_tob_col = np.concatenate((disc.g_tob, np.zeros(N_AUG)))[:, np.newaxis]
        self._hold_slope = -1.0 / float(disc.g_tob[lin.bit_index])  # dT_hold / dw_free
        # F's linear part (module doc), the bit-torque terms added per step
        self._f_linear = np.eye(self.n)
        self._f_linear[: self.n_x, : self.n_x] = disc.ad
        self.channels = self._channels()
        names = list(self.channels)
        self.index = {c: i for i, c in enumerate(names)}
        self.h_all = np.array([self.channels[c].h_x for c in names])
        self.hu_all = np.array([self.channels[c].h_u for c in names])

    @property
    def top_mode(self) -> str:
        return self.lin.top_mode

    def _channels(self) -> dict[str, Channel]:
        lin, chain = self.lin, self.chain
        n = self.n
        c = chain.damping_matrix_nms_rad
        k = chain.stiffness_nm_rad
        tw = lin.twist_index
        ne = chain.n_elements

        def aug(v: np.ndarray) -> np.ndarray:
            out = np.zeros(n)
            out[: self.n_x] = v
            return out

        surf_x = c[0] @ lin.omega_x
        surf_x[tw] += k[0]
        down_x = -(c[-1] @ lin.omega_x)
        down_x[tw + ne - 1] += k[-1]
        channels = {
            "top_speed": Channel("top_speed", aug(lin.omega_x[0]), float(lin.omega_u[0])),
            "surface_torque": Channel("surface_torque", aug(surf_x), float(c[0] @ lin.omega_u)),
            "bit_speed": Channel("bit_speed", aug(lin.omega_x[-1]), float(lin.omega_u[-1])),
            "downhole_torque": Channel(
                "downhole_torque", aug(down_x), float(-(c[-1] @ lin.omega_u))
            ),
        }
        if lin.top_mode != KINEMATIC:
            channels["motor_torque"] = Channel(
                "motor_torque", aug(lin.motor_torque_x), float(lin.motor_torque_u)
            )
        return channels

    def input_name(self) -> str:
        """Which surface field drives the model: speed, set point or motor torque. A
        ``setpoint`` top (kinematic or PI) is driven by the set point, which the model
        follows exactly, not by the noisy measured speed."""
        if self.top_mode == TORQUE:
            return MOTOR_TORQUE.field
        return SETPOINT.field if self.model.top_boundary == "setpoint" else TOP_SPEED.field

    def string_state(self, xa: np.ndarray, aux: StringState) -> StringState:
        """The Stepper's state for the augmented mean ``xa`` with the memory of ``aux``."""
        z_eff = list(aux.z_eff)
        z_eff[self._i_corr] = (float(xa[self.i_scale]), float(xa[self.i_offset]))
        w = float(xa[self.bit_index])
        return StringState(
            xa[: self.n_x], w, aux.alpha_rad_s2, aux.phi_bit_rad, aux.stuck, aux.z_law, tuple(z_eff)
        )

    def initial(self, u: float, wob_n: float, moving: bool) -> tuple[np.ndarray, StringState]:
        """Augmented mean and memory at rest or in steady rotation at input ``u``."""
        if moving and self.top_mode != TORQUE:
            s, _ = self.stepper.steady_state(u, wob_n)
        else:
            s = self.stepper.rest_state()
        xa = np.concatenate([s.x, [1.0, 0.0]])
        return xa, self.string_state(xa, s)

    def predicted(self, xa: np.ndarray, u: float, channels: Sequence[str]) -> np.ndarray:
        """The channels' values in state ``xa`` at input ``u``."""
        return np.array([self.channels[c].h_x @ xa + self.channels[c].h_u * u for c in channels])

    def propagate(
        self, xa: np.ndarray, aux: StringState, t_s: float, u0: float, u1: float, wob_n: float
    ) -> tuple[np.ndarray, StringState, np.ndarray, float, np.ndarray]:
        """One step: (mean, memory, F, TOB held over the step, its gradient in ``xa``)."""
        stepper = self.stepper
        s = self.string_state(xa, aux)
        ib = self.bit_index
        x_free = stepper.free_prediction(s, t_s, u0, u1)
        w_free = float(x_free[ib])
        law = stepper.bit_law(s, t_s, wob_n)
        s1, out = stepper.finish_step(s, x_free, t_s, wob_n, law)
        t_base = out.tob_nm
        if s1.stuck:
            # held: the torque is the hold torque w_free / b, whatever w0, s and b are
            d_wfree, d_w0, d_s, d_b = self._hold_slope, 0.0, 0.0, 0.0
        else:
            # w0, s and b leave the free prediction as it is: only the bit torque is redone
            # (w_free alone leaves the law's evaluation at the start as it is)
            hw = 1e-6 * max(1.0, abs(s.omega_bit_rad_s))
            d_wfree = (stepper.bit_torque(s, w_free + hw, t_s, wob_n, law)[0] - t_base) / hw
            w_pert = _with_omega(s, s.omega_bit_rad_s + hw)
            d_w0 = (stepper.bit_torque(w_pert, w_free, t_s, wob_n)[0] - t_base) / hw
            hs = 1e-6
            d_s = (self._perturbed(s, 0, hs, w_free, t_s, wob_n) - t_base) / hs
            hb = 1e-6 * max(abs(t_base), 1e-6)
            d_b = (self._perturbed(s, 1, hb, w_free, t_s, wob_n) - t_base) / hb
        dt_dx = d_wfree * self._ad_bit
        dt_dx[ib] += d_w0
        grad = np.concatenate((dt_dx, (d_s, d_b)))
        f = self._f_linear + self._g_tob_col * grad
        if s1.stuck:
            f[ib] = 0.0  # a held bit ends the step at rest, exactly
        x_new = np.concatenate((s1.x, xa[self.n_x :]))
        return x_new, s1, f, t_base, grad

    def _perturbed(
        self, s: StringState, which: int, h: float, w_free: float, t_s: float, wob_n: float
    ) -> float:
        z_eff = list(s.z_eff)
        z = list(z_eff[self._i_corr])
        z[which] += h
        z_eff[self._i_corr] = tuple(z)
        return self.stepper.bit_torque(_with_z_eff(s, tuple(z_eff)), w_free, t_s, wob_n)[0]

    def travel_time_s(self) -> float:
        """Torsional travel time top to bit: a quarter period of the first top-fixed mode."""
        from twin.analysis.modes import natural_frequencies

        f1 = natural_frequencies(self.chain, "top_fixed", 1).frequencies_hz[0]
        return 0.25 / f1 if f1 > 0 else math.inf


# Stepper states differing in one field, built directly (the Jacobian's hot path).
def _with_omega(s: StringState, omega_rad_s: float) -> StringState:
    return StringState(s.x, omega_rad_s, s.alpha_rad_s2, s.phi_bit_rad, s.stuck, s.z_law, s.z_eff)


def _with_z_eff(s: StringState, z_eff: tuple[State, ...]) -> StringState:
    return StringState(
        s.x, s.omega_bit_rad_s, s.alpha_rad_s2, s.phi_bit_rad, s.stuck, s.z_law, z_eff
    )
