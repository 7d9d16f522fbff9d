"""The wave equation of the string solved along its characteristics.

Each cell is one step of travel long (c dt), so the waves f = T + Z w (down) and
g = T - Z w (up) of d'Alembert's solution of seed 001_f77267d81116d73d Eq. (6) move one cell
per step without numerical dispersion. The nodes between cells carry what the waves do not:
point inertias (the top drive, sections shorter than a cell, the bit), the Kelvin-Voigt
dampers of the cells, mud drag and wall friction, the top drive's motor and the bit-rock
torque. All nodes are solved together each step, implicitly in speed (backward Euler for the
inertias and dampers, a banded symmetric system factored once); the bit's stick-slip is
decided exactly on that system: the bit is held when the torque needed to hold it stays
within the breakaway torque, else it slips with its kinetic torque.

Top boundary: a top drive of inertia J_T under a PI speed loop on its set point (seed 001
Eq. (5)), or the set point imposed as the top speed (seed 001 Eq. (2)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import cholesky_banded, get_lapack_funcs
from scipy.optimize import brentq

from twin.errors import WaveSimError
from twin.wavesim.bit import BitCurve, Hidden
from twin.wavesim.string import WaveString

TOPS = ("pi", "speed")
# Eight 8-byte channels a step are recorded: 2**26 steps are 4 GiB.
MAX_STEPS = 2**26


@dataclass(frozen=True)
class TopDrive:
    """Speed loop of the top drive: motor torque = kp e + ki integral(e), e = set point - w.
    ``top = "speed"`` imposes the set point on the top instead."""

    top: str = "pi"
    kp_nms: float = 1.0e4
    ki_nm: float = 2.0e4

    def __post_init__(self) -> None:
        if self.top not in TOPS:
            raise WaveSimError(f"top must be one of {', '.join(TOPS)}, got {self.top!r}")


@dataclass(frozen=True)
class Schedule:
    """Set point (rad/s) and WOB (N) at the bit as piecewise-linear functions of time (s),
    held beyond their last point."""

    t_s: tuple[float, ...]
    setpoint_rad_s: tuple[float, ...]
    wob_n: tuple[float, ...]

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.interp(t, self.t_s, self.setpoint_rad_s), np.interp(t, self.t_s, self.wob_n)


@dataclass(frozen=True)
class Run:
    """The truth of a run at every step (SI)."""

    t_s: np.ndarray
    setpoint_rad_s: np.ndarray
    top_rad_s: np.ndarray
    bit_rad_s: np.ndarray
    motor_torque_nm: np.ndarray
    surface_torque_nm: np.ndarray  # shaft torque just below the top drive
    downhole_torque_nm: np.ndarray  # shaft torque in the cell above the bit
    tob_nm: np.ndarray
    wob_n: np.ndarray
    stick: np.ndarray
    effects: tuple[str, ...] = field(default=())


def _slip_speed(
    curve: BitCurve, wob_n: float, scale: float, free_rad_s: float, gain: float
) -> float:
    """The slipping bit's speed s = free - gain * T_kinetic(s): ``free`` the speed it would
    reach without bit torque, ``gain`` its speed per N·m of bit torque over the step. The
    right side falls with s wherever the curve does not fall faster than 1 / gain (far
    beyond any bit law), so the root on [0, free] is unique."""

    def residual(s: float) -> float:
        return s - free_rad_s + gain * scale * curve.kinetic_nm(s, wob_n)

    if residual(free_rad_s) <= 0:  # no kinetic torque at that speed
        return free_rad_s
    return float(brentq(residual, 0.0, free_rad_s, xtol=1e-12))


def simulate(
    string: WaveString,
    curve: BitCurve,
    schedule: Schedule,
    *,
    duration_s: float,
    dt_s: float = 1e-3,
    drive: TopDrive | None = None,
    hidden: Hidden | None = None,
) -> Run:
    """Run the string from rest (no twist, no speed) for ``duration_s``."""
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise WaveSimError(f"duration must be > 0 s, got {duration_s!r}")
    drive = drive or TopDrive()
    hidden = hidden or Hidden()
    grid = string.grid(dt_s)
    z = grid.impedance_nms
    n = grid.n_nodes
    z_up = np.concatenate([[0.0], z])  # cell above each node
    z_dn = np.concatenate([z, [0.0]])  # cell below each node
    # Kelvin-Voigt: a cell of stiffness G J / dx = Z / dt gets a damper eta Z / dt with
    # eta = 2 zeta / omega_1 from the first flexible mode of the free string
    if string.damping_ratio > 0:
        omega1 = 2 * math.pi * float(string.frequencies_hz(1)[0])
        c_cell = 2 * string.damping_ratio / omega1 * z / dt_s
    else:
        c_cell = np.zeros_like(z)
    c_up = np.concatenate([[0.0], c_cell])
    c_dn = np.concatenate([c_cell, [0.0]])
    mud = np.zeros(n)
    if hidden.mud is not None:
        mud = hidden.mud.beta_nms_per_m * grid.node_lengths_m(hidden.mud.top_m, hidden.mud.bottom_m)
    wall = hidden.wall
    wall_lengths = grid.node_lengths_m(wall.top_m, wall.bottom_m) if wall else np.zeros(n)
    inertia_dt = grid.inertia_kg_m2 / dt_s
    diag = inertia_dt + z_up + z_dn + c_up + c_dn + mud
    diag[0] += string.top_damping_nms
    diag[-1] += string.bit_damping_nms
    if wall is not None:
        # explicit wall torque: its slope must stay below what holds each node
        slope = wall.torque_nm_per_m * wall_lengths / wall.w_reg_rad_s
        if np.any(slope > diag):
            raise WaveSimError(
                f"wall friction too steep for the step: raise w_reg_rad_s above "
                f"{wall.w_reg_rad_s * float(np.max(slope / diag)):.3g} rad/s"
            )
    pi_gain = drive.kp_nms + drive.ki_nm * dt_s
    first = 0
    if drive.top == "pi":
        diag[0] += pi_gain
    else:
        first = 1  # the top node's speed is given
    # symmetric banded matrix of the free nodes, upper form for cholesky_banded
    band = np.zeros((2, n - first))
    band[1] = diag[first:]
    band[0, 1:] = -c_cell[first:]
    factor = cholesky_banded(band)
    # LAPACK's banded Cholesky solve, called directly: the step loop cannot afford the
    # input checks of scipy's wrapper
    pbtrs = get_lapack_funcs("pbtrs", (factor,))

    def solve(b: np.ndarray) -> np.ndarray:
        x, info = pbtrs(factor, b, lower=0)
        if info != 0:
            raise WaveSimError(f"banded solve failed (LAPACK info {info})")
        return x

    unit = np.zeros(n - first)
    unit[-1] = 1.0
    w_bit = solve(unit)  # speed response to a unit torque on the bit
    w_nn = float(w_bit[-1])

    steps = max(1, round(duration_s / dt_s))
    if steps > MAX_STEPS:
        raise WaveSimError(
            f"{duration_s:g} s at {dt_s:g} s is {steps} steps, more than the {MAX_STEPS} whose "
            "record fits in memory: shorten the run or lengthen the step"
        )
    t = np.arange(steps + 1) * dt_s
    setpoint, wob0 = schedule.at(t)
    rec = {k: np.zeros(steps + 1) for k in ("top", "bit", "motor", "surf", "down", "tob", "wob")}
    stick = np.zeros(steps + 1, dtype=bool)
    stick[0] = True
    rec["wob"][0] = float(wob0[0])
    f_in = np.zeros(n)  # down-going wave arriving at each node from above
    g_in = np.zeros(n)  # up-going wave arriving from below
    omega = np.zeros(n)
    integral = 0.0
    phi_bit = 0.0
    rhs = np.empty(n)
    for k in range(1, steps + 1):
        tk = float(t[k])
        wob = float(wob0[k])
        if hidden.lobes is not None:
            wob = hidden.lobes.wob_n(wob, phi_bit)
        scale = hidden.formation.factor(tk) if hidden.formation else 1.0
        np.multiply(inertia_dt, omega, out=rhs)
        rhs += f_in
        rhs -= g_in
        if wall is not None:
            rhs -= wall.torque_nm(wall_lengths, omega)
        sp = float(setpoint[k])
        if first == 0:
            rhs[0] += pi_gain * sp + drive.ki_nm * integral
        else:
            rhs[1] += c_cell[0] * sp
        u = solve(rhs[first:])
        # bit: speed = u_N - T_b w_NN; held if the holding torque is within breakaway
        u_n = float(u[-1])
        hold = u_n / w_nn
        static = scale * curve.static_nm(wob)
        if abs(hold) <= static:
            tob, stuck = hold, True
        else:
            direction = 1.0 if hold > 0 else -1.0
            speed = _slip_speed(curve, wob, scale, abs(u_n), w_nn)
            tob, stuck = direction * scale * curve.kinetic_nm(speed, wob), False
        sol = u - tob * w_bit
        if first == 1:
            omega[0] = sp
        omega[first:] = sol
        if stuck:
            omega[-1] = 0.0
        integral += dt_s * (sp - omega[0])
        t_up = f_in - z_up * omega  # elastic torque at the bottom of the cell above
        t_dn = g_in + z_dn * omega  # and at the top of the cell below
        damper = c_cell * (omega[:-1] - omega[1:])
        surf = float(t_dn[0] + damper[0])
        if first == 0:
            motor = drive.kp_nms * (sp - omega[0]) + drive.ki_nm * integral
        else:
            motor = surf + float(
                inertia_dt[0] * (omega[0] - rec["top"][k - 1]) + string.top_damping_nms * omega[0]
            )
        rec["top"][k], rec["bit"][k] = omega[0], omega[-1]
        rec["motor"][k], rec["surf"][k] = motor, surf
        rec["down"][k] = float(t_up[-1] + damper[-1])
        rec["tob"][k], rec["wob"][k] = tob, wob
        stick[k] = stuck
        phi_bit += dt_s * omega[-1]
        # waves leaving each node reach the neighbouring nodes at the next step
        f_out = t_dn + z_dn * omega
        g_out = t_up - z_up * omega
        f_in[1:] = f_out[:-1]
        g_in[:-1] = g_out[1:]
    if not np.all(np.isfinite(rec["bit"])):
        raise WaveSimError("the run produced a non-finite speed")
    return Run(
        t_s=t,
        setpoint_rad_s=setpoint,
        top_rad_s=rec["top"],
        bit_rad_s=rec["bit"],
        motor_torque_nm=rec["motor"],
        surface_torque_nm=rec["surf"],
        downhole_torque_nm=rec["down"],
        tob_nm=rec["tob"],
        wob_n=rec["wob"],
        stick=stick,
        effects=hidden.names(),
    )
