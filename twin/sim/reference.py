"""Reference integration with ``scipy.integrate.solve_ivp``: the route the seeds take.

The bit-rock law enters as a smooth function, its sign regularized as
T(w) * tanh(|w| / eps) (seed 003_9ed0fe971ef462ea Eq. 4-2), so it has no exact stick; it is
used to cross-check the exact fixed-step simulator on runs without stick and as the
benchmark's peers (seed 000_51bd42a042b0634d Sect. 3 integrates with Runge-Kutta).
Memory laws and effects with state are not supported here.

With ``jacobian=True`` the implicit methods (Radau, BDF, LSODA) get the Jacobian of the
ODE x' = A x + b_u u + b_tob TOB(w_bit): the string's state matrix A plus, in the bit
speed's column, b_tob dTOB/dw. The regularization is differentiated exactly,
d/dw [T tanh(|w|/eps)] = T' tanh(|w|/eps) + T sign(w) (1 - tanh^2(|w|/eps)) / eps; the law has no
derivative of its own, so T' is a one-sided difference in the direction of motion, as the
fixed-step simulator linearizes it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from twin.errors import SimulationError
from twin.physics.base import BitContext
from twin.physics.model import Model
from twin.rig import LumpedChain
from twin.sim.simulator import Drive, SimResult, Stepper, _result


def simulate_reference(
    chain: LumpedChain,
    model: Model,
    drive: Drive,
    *,
    duration_s: float,
    start: str = "steady",
    method: str = "Radau",
    rtol: float = 1e-8,
    atol: float = 1e-8,
    output_dt_s: float = 0.01,
    regularization_rad_s: float = 0.01,
    jacobian: bool = False,
) -> SimResult:
    if model.law.state_size > 0 or any(e.state_size > 0 for e in model.effects):
        raise SimulationError("the reference integrator supports memoryless laws and effects")
    if jacobian and any(e.overrides("node_torques_nm") for e in model.effects):
        raise SimulationError("the reference Jacobian has no node torques (use jacobian=False)")
    # the stepper is built for its linear system, hooks and steady start, never stepped
    stepper = Stepper(chain, model, output_dt_s)
    lin, hooks, bit, effects = stepper.lin, stepper.hooks, stepper.bit, stepper.effects
    extra_cg = stepper.extra_cg
    z_eff = [e.initial_state() for e in effects]
    radius, depth = chain.bit_radius_m, chain.bit_depth_m
    eps = regularization_rad_s
    n_out = round(duration_s / output_dt_s) + 1
    t_out = np.linspace(0.0, duration_s, n_out)
    u_out, wob_out = drive.sample(t_out, start)
    ib = lin.bit_index

    def inputs(t: float) -> tuple[float, float]:
        u, w = drive.sample(np.array([t]), start)
        return float(u[0]), float(w[0])

    def kinetic(t: float, omega: float, wob: float) -> float:
        ctx = bit.context(BitContext(t, omega, 0.0, wob, 0.0, depth, radius), z_eff)
        return bit.kinetic(ctx, omega, (), z_eff)

    def tob(t: float, omega: float, wob: float) -> float:
        return kinetic(t, omega, wob) * math.tanh(abs(omega) / eps)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        u, wob = inputs(t)
        dx = lin.a @ x + lin.b_u * u + lin.b_tob * tob(t, float(x[ib]), wob)
        if hooks.nodes:
            omega_nodes = lin.omega_x @ x + lin.omega_u * u
            f = sum(
                (e.node_torques_nm(t, omega_nodes, z_eff[i]) for i, e in hooks.nodes),
                start=np.zeros(chain.n_nodes),
            )
            dx += lin.b_nodes @ f
        return dx

    def jac(t: float, x: np.ndarray) -> np.ndarray:
        _, wob = inputs(t)
        omega = float(x[ib])
        sgn = math.copysign(1.0, omega)
        h = max(1e-6, 1e-4 * abs(omega))
        # at rest the law's sign is 0: its limit in the direction of motion is the one wanted
        t0 = kinetic(t, omega if omega != 0.0 else sgn * h, wob)
        slope = (kinetic(t, omega + sgn * h, wob) - t0) * sgn / h
        th = math.tanh(abs(omega) / eps)
        dtob = slope * th + t0 * sgn * (1.0 - th * th) / eps
        j = lin.a.copy()
        j[:, ib] += lin.b_tob * dtob
        return j

    if start == "steady":
        x0 = stepper.steady_state(float(u_out[0]), float(wob_out[0]))[0].x
    else:
        x0 = np.zeros(lin.n_states)
    options = {"jac": jac} if jacobian else {}
    sol = solve_ivp(
        rhs,
        (0.0, duration_s),
        x0,
        method=method,
        t_eval=t_out,
        rtol=rtol,
        atol=atol,
        **options,
    )
    if not sol.success:
        raise SimulationError(f"solve_ivp ({method}) failed: {sol.message}")
    xs = sol.y.T
    tob_out = np.array(
        [tob(t, float(x[ib]), w) for t, x, w in zip(t_out, xs, wob_out, strict=True)]
    )
    omega_bit = xs[:, ib]
    phi = np.concatenate(
        [[0.0], np.cumsum(0.5 * (omega_bit[1:] + omega_bit[:-1]) * np.diff(t_out))]
    )
    return _result(
        chain,
        lin,
        t_out,
        u_out,
        np.arange(n_out),
        xs,
        tob_out,
        wob_out,
        np.abs(omega_bit) < eps,
        phi,
        output_dt_s,
        extra_cg,
        tuple(e.name for e in effects),
    )
