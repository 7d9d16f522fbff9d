"""The linear part of the lumped string as a state-space system and its exact discretization.

State x = [speeds of the dynamic nodes, twist of every element, PI integral (if any)].
Twists instead of angles keep the matrix free of the rigid-body double zero, so the matrix
exponential is well conditioned for a free top. The equations are seed 000_51bd42a042b0634d
Eq. 1-2, M q'' + C q' + K q = F, written per node:

    J_i w_i' = K_{i-1} d_{i-1} - K_i d_i - sum_j C_ij w_j - c_g,i w_i + T_ext,i
    d_e'     = w_e - w_{e+1}

Top boundaries: a kinematic top (``measured_speed``, ``setpoint`` without PI) makes w_0 the
input u; ``measured_torque`` drives the top-drive inertia with the motor torque u; ``setpoint``
with a PI loop (seed 001_f77267d81116d73d Eq. 5, seed 003_9ed0fe971ef462ea Eq. 2-1) adds the
integral of the speed error as a state: T_m = kp (u - w_0) + ki * integral(u - w_0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from twin.errors import SimulationError
from twin.rig import LumpedChain

KINEMATIC = "kinematic"
TORQUE = "torque"
PI = "pi"


@dataclass(frozen=True)
class LinearString:
    """x' = A x + b_u u + b_t (-TOB) + B_f (-f); outputs are linear maps of (x, u)."""

    a: np.ndarray
    b_u: np.ndarray  # (n,)
    b_tob: np.ndarray  # (n,) column for +TOB acting against the bit
    b_nodes: np.ndarray  # (n, N) columns for resisting torques on every node
    omega_x: np.ndarray  # (N, n) node speeds from x
    omega_u: np.ndarray  # (N,) node speeds from u
    motor_torque_x: np.ndarray  # (n,) motor torque (PI or input), excluding J_0*w_0'
    motor_torque_u: float
    top_mode: str
    bit_index: int  # index of the bit speed in x
    pi_index: int  # index of the PI integral in x, -1 if none
    twist_index: int  # index of the first element twist in x
    n_nodes: int

    @property
    def n_states(self) -> int:
        return int(self.a.shape[0])

    @property
    def node_index(self) -> np.ndarray:
        """Per node, the index of its speed in x; -1 where the speed is the top input u."""
        index = np.full(self.n_nodes, -1, dtype=np.int64)
        rows, cols = np.nonzero(self.omega_x)
        index[rows] = cols
        return index

    def node_speeds(self, xs: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Node speeds (records x nodes) of states ``xs`` (records x n) and inputs ``u``: the
        map ``omega_x``, ``omega_u``, taken by index (both are selections)."""
        index = self.node_index
        speeds = xs[:, np.maximum(index, 0)]
        speeds[:, index < 0] = u[:, None]
        return speeds


def top_mode_for(top_boundary: str, pi_gains: tuple[float, float] | None) -> str:
    if top_boundary == "measured_torque":
        return TORQUE
    if top_boundary == "setpoint" and pi_gains is not None:
        return PI
    if top_boundary in ("measured_speed", "setpoint"):
        return KINEMATIC
    raise SimulationError(f"unknown top boundary {top_boundary!r}")


def build_linear(
    chain: LumpedChain,
    top_boundary: str,
    pi_gains: tuple[float, float] | None = None,
    extra_ground_damping: np.ndarray | None = None,
) -> LinearString:
    """Assemble the state-space matrices of the string for a top boundary."""
    mode = top_mode_for(top_boundary, pi_gains)
    n = chain.n_nodes
    j = chain.inertia_kg_m2
    k = chain.stiffness_nm_rad
    c = np.array(chain.damping_matrix_nms_rad)
    cg = np.array(chain.ground_damping_nms_rad)
    if extra_ground_damping is not None:
        cg = cg + extra_ground_damping
    c_full = c + np.diag(cg)

    first = 1 if mode == KINEMATIC else 0  # first dynamic node
    nd = n - first
    ne = n - 1
    n_states = nd + ne + (1 if mode == PI else 0)
    tw0 = nd  # first twist index
    a = np.zeros((n_states, n_states))
    b_u = np.zeros(n_states)
    # node speed i in terms of (x, u)
    omega_x = np.zeros((n, n_states))
    omega_u = np.zeros(n)
    for i in range(n):
        if i < first:
            omega_u[i] = 1.0
        else:
            omega_x[i, i - first] = 1.0

    for i in range(first, n):
        row = i - first
        if i >= 1:
            a[row, tw0 + i - 1] += k[i - 1] / j[i]
        if i <= n - 2:
            a[row, tw0 + i] -= k[i] / j[i]
        a[row, :] -= (c_full[i, :] @ omega_x) / j[i]
        b_u[row] -= (c_full[i, :] @ omega_u) / j[i]
    for e in range(ne):
        a[tw0 + e, :] += omega_x[e] - omega_x[e + 1]
        b_u[tw0 + e] += omega_u[e] - omega_u[e + 1]

    pi_index = -1
    motor_x = np.zeros(n_states)
    motor_u = 0.0
    if mode == TORQUE:
        b_u[0] += 1.0 / j[0]
        motor_u = 1.0
    elif mode == PI:
        kp, ki = pi_gains  # type: ignore[misc]
        pi_index = n_states - 1
        a[pi_index, :] -= omega_x[0]
        b_u[pi_index] += 1.0
        motor_x = -kp * omega_x[0]
        motor_x[pi_index] += ki
        motor_u = kp
        a[0, :] += motor_x / j[0]
        b_u[0] += kp / j[0]

    b_nodes = np.zeros((n_states, n))
    for i in range(first, n):
        b_nodes[i - first, i] = -1.0 / j[i]
    b_tob = b_nodes[:, n - 1].copy()

    return LinearString(
        a=a,
        b_u=b_u,
        b_tob=b_tob,
        b_nodes=b_nodes,
        omega_x=omega_x,
        omega_u=omega_u,
        motor_torque_x=motor_x,
        motor_torque_u=motor_u,
        top_mode=mode,
        bit_index=n - 1 - first,
        pi_index=pi_index,
        twist_index=tw0,
        n_nodes=n,
    )


@dataclass(frozen=True)
class DiscreteString:
    """x_{k+1} = ad x_k + g_u0 u_k + g_u1 (u_{k+1} - u_k) + g_tob TOB_k + g_nodes f_k.

    Exact for the linear part with a first-order hold on the top input and a zero-order
    hold on the bit and node torques over each step.
    """

    dt_s: float
    ad: np.ndarray
    g_u0: np.ndarray
    g_u1: np.ndarray
    g_tob: np.ndarray
    g_nodes: np.ndarray


def discretize(lin: LinearString, dt_s: float, with_nodes: bool = True) -> DiscreteString:
    """Exact discretization by one matrix exponential of the augmented system.

    ``with_nodes=False`` skips the node-torque columns (no effect applies node torques),
    which keeps the exponential small: it dominates the set-up cost of a run.
    """
    if not dt_s > 0:
        raise SimulationError(f"time step must be > 0, got {dt_s!r}")
    n = lin.n_states
    columns = [lin.b_u[:, None], lin.b_tob[:, None]]
    if with_nodes:
        columns.append(lin.b_nodes)
    b = np.hstack(columns)
    nb = b.shape[1]
    z = np.zeros((n + nb + 1, n + nb + 1))
    z[:n, :n] = lin.a * dt_s
    z[:n, n : n + nb] = b * dt_s
    z[n, n + nb] = 1.0  # ramp of the top input only
    f = scipy.linalg.expm(z)
    ad = f[:n, :n]
    g0 = f[:n, n : n + nb]
    if not np.all(np.isfinite(ad)):
        raise SimulationError("matrix exponential of the string is not finite")
    return DiscreteString(
        dt_s=dt_s,
        ad=ad,
        g_u0=g0[:, 0].copy(),
        g_u1=f[:n, n + nb].copy(),
        g_tob=g0[:, 1].copy(),
        g_nodes=g0[:, 2:].copy() if with_nodes else np.zeros((n, 0)),
    )
