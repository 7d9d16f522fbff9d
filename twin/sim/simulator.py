"""Fixed-step simulator of the lumped string, real-time capable and robust through stick.

The linear string advances exactly (matrix exponential, ``twin.sim.linear``). The bit torque
is found per step so that stick is held exactly: with the free prediction w_free of the bit
speed at the end of the step and its sensitivity b to a constant bit torque (both exact),

* at rest, the torque that keeps the bit at rest is T_hold = w_free / b; the bit stays stuck
  while |T_hold| <= T_static (the law's breakaway torque, after effects);
* while slipping, the kinetic torque is linearized about the current speed (slope s) and
  taken implicitly with weight theta: T = T0 + theta s (w_new - w0), w_new = w_free - b T.
  theta = 1/2 (trapezoidal, second order) while b s <= 2; on steeper slopes
  theta = 1 - 1/(b s), the smallest weight whose amplification 1 - b s (1 - theta) /
  (1 + theta b s) stays >= 0, so a stiff law (tanh near rest) cannot ring from step to
  step. Slopes below -1/(2b) are clipped so the step stays solvable on steep weakening;
* a slip that would carry the bit through zero ends in stick when |T_hold| <= T_static.

Distributed (node) torques from effects are smooth by contract and are held over the step.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from replay.channels import MAX_RPM, MAX_WOB_N
from replay.units import RAD_S_PER_RPM
from twin.errors import SimulationError
from twin.physics.base import BitContext, EffectBase, State
from twin.physics.model import Model, parse_model
from twin.rig import LumpedChain, parse_rig
from twin.sim.bitstep import clipped_slope, implicit_slip, probe_rad_s
from twin.sim.linear import KINEMATIC, PI, TORQUE, LinearString, build_linear, discretize

STARTS = ("rest", "steady")
# ``DRILL_TWIN_SIMULATOR=python`` makes every run that does not choose step in Python (the
# reference loop), so a whole command can be timed or checked against it.
LOOP_ENV = "DRILL_TWIN_SIMULATOR"
# A set point or WOB beyond the channel table's plausible range is a unit error.
MAX_SPEED_RPM = MAX_RPM
# A run whose records would take more memory than this is refused before anything is
# allocated (a 1e9 s run at 5 ms asked for 1.46 TiB).
MAX_RECORD_BYTES = 4 * 2**30
# A step beyond a second cannot follow stick-slip (periods of seconds, seed 000 Fig. 2).
MAX_STEP_S = 1.0
# No run longer than this fits MAX_RECORD_BYTES, even at the coarsest step and with the
# smallest model (two states: 9 words a step), so a flag asking for more is refused at once.
MAX_DURATION_S = MAX_RECORD_BYTES / (8 * 9) * MAX_STEP_S


@dataclass(frozen=True)
class Drive:
    """Inputs of a run: top input (rad/s speed or N·m motor torque) and WOB (N) over time."""

    srpm_rad_s: float | None = None
    wob_const_n: float | None = None
    ramp_s: float = 10.0
    t_s: np.ndarray | None = None
    top: np.ndarray | None = None
    wob_n: np.ndarray | None = None

    @classmethod
    def constant(cls, srpm_rpm: float, wob_n: float, ramp_s: float = 10.0) -> Drive:
        """Constant surface speed set point and WOB; from rest the top ramps up over ramp_s."""
        if not (math.isfinite(srpm_rpm) and abs(srpm_rpm) <= MAX_SPEED_RPM):
            raise SimulationError(
                f"surface speed must be finite and within +-{MAX_SPEED_RPM:g} rpm, "
                f"got {srpm_rpm!r} rpm"
            )
        if not (math.isfinite(wob_n) and 0 <= wob_n <= MAX_WOB_N):
            raise SimulationError(f"WOB must be within 0 .. {MAX_WOB_N:g} N, got {wob_n!r}")
        if not ramp_s > 0:
            raise SimulationError(f"ramp time must be > 0 s, got {ramp_s!r}")
        return cls(srpm_rad_s=srpm_rpm * RAD_S_PER_RPM, wob_const_n=wob_n, ramp_s=ramp_s)

    @classmethod
    def series(cls, t_s: np.ndarray, top: np.ndarray, wob_n: np.ndarray) -> Drive:
        """Sampled inputs, interpolated linearly (held at the ends)."""
        t_s, top, wob_n = (np.asarray(a, dtype=float) for a in (t_s, top, wob_n))
        if not (t_s.ndim == 1 and t_s.shape == top.shape == wob_n.shape and t_s.size >= 1):
            raise SimulationError("drive series need 1-D arrays of one length")
        if not np.all(np.isfinite(t_s)) or np.any(np.diff(t_s) <= 0):
            raise SimulationError("drive time stamps must be finite and strictly increasing")
        if not (np.all(np.isfinite(top)) and np.all(np.isfinite(wob_n))):
            raise SimulationError("drive values must be finite")
        return cls(t_s=t_s, top=top, wob_n=wob_n)

    @property
    def is_series(self) -> bool:
        return self.t_s is not None

    def sample(self, t_s: np.ndarray, start: str) -> tuple[np.ndarray, np.ndarray]:
        if self.is_series:
            return (
                np.interp(t_s, self.t_s, self.top),  # type: ignore[arg-type]
                np.interp(t_s, self.t_s, self.wob_n),  # type: ignore[arg-type]
            )
        ramp = np.clip(t_s / self.ramp_s, 0.0, 1.0) if start == "rest" else np.ones_like(t_s)
        return self.srpm_rad_s * ramp, np.full_like(t_s, self.wob_const_n)  # type: ignore[operator]


@dataclass(frozen=True)
class SimResult:
    """Named output channels of a run, SI units, sampled at ``t_s``."""

    t_s: np.ndarray
    omega_top_rad_s: np.ndarray
    omega_bit_rad_s: np.ndarray
    surface_torque_nm: np.ndarray  # string torque at the top (torque sub)
    motor_torque_nm: np.ndarray  # top-drive motor torque
    tob_nm: np.ndarray  # torque on bit
    downhole_torque_nm: np.ndarray  # string torque in the element above the bit (sub)
    twist_rad: np.ndarray  # total twist top to bit
    wob_n: np.ndarray  # WOB seen by the bit (after effects)
    stick: np.ndarray  # bool: bit held at rest
    phi_bit_rad: np.ndarray
    effects_active: tuple[str, ...] = field(default=())

    def channels(self) -> dict[str, np.ndarray]:
        return {
            name: getattr(self, name)
            for name in (
                "t_s",
                "omega_top_rad_s",
                "omega_bit_rad_s",
                "surface_torque_nm",
                "motor_torque_nm",
                "tob_nm",
                "downhole_torque_nm",
                "twist_rad",
                "wob_n",
                "stick",
                "phi_bit_rad",
            )
        }

    def after(self, t0_s: float) -> SimResult:
        """The part of the run from ``t0_s`` on."""
        keep = self.t_s >= t0_s
        values = {k: v[keep] for k, v in self.channels().items()}
        return SimResult(**values, effects_active=self.effects_active)


@dataclass(frozen=True)
class _Hooks:
    wob: tuple[tuple[int, EffectBase], ...]
    static: tuple[tuple[int, EffectBase], ...]
    kinetic: tuple[tuple[int, EffectBase], ...]
    nodes: tuple[tuple[int, EffectBase], ...]
    stateful: tuple[tuple[int, EffectBase], ...]

    @classmethod
    def of(cls, effects: tuple[EffectBase, ...]) -> _Hooks:
        def having(hook: str) -> tuple[tuple[int, EffectBase], ...]:
            return tuple((i, e) for i, e in enumerate(effects) if e.overrides(hook))

        return cls(
            wob=having("wob_n"),
            static=having("static_torque_nm"),
            kinetic=having("kinetic_torque_nm"),
            nodes=having("node_torques_nm"),
            stateful=tuple(
                (i, e) for i, e in enumerate(effects) if e.state_size > 0 or e.overrides("advance")
            ),
        )


class _Bit:
    """Bit-rock torque of a model at one step: law and effects threaded in model order."""

    def __init__(self, model: Model, hooks: _Hooks) -> None:
        self.law = model.law
        self.hooks = hooks

    def context(self, ctx: BitContext, z_eff: list[State]) -> BitContext:
        for i, e in self.hooks.wob:
            wob = e.wob_n(ctx, z_eff[i])
            ctx = BitContext(
                ctx.t_s,
                ctx.omega_rad_s,
                ctx.alpha_rad_s2,
                wob,
                ctx.phi_rad,
                ctx.depth_m,
                ctx.radius_m,
            )
        return ctx

    def static(self, ctx: BitContext, z_law: State, z_eff: list[State]) -> float:
        ts = self.law.static_torque_nm(ctx, z_law)
        for i, e in self.hooks.static:
            ts = e.static_torque_nm(ctx, ts, z_eff[i])
        return max(ts, 0.0)

    def kinetic(self, ctx: BitContext, omega: float, z_law: State, z_eff: list[State]) -> float:
        tk = self.law.kinetic_torque_nm(ctx, omega, z_law)
        for i, e in self.hooks.kinetic:
            tk = e.kinetic_torque_nm(ctx, omega, tk, z_eff[i])
        return tk


class StringState(NamedTuple):
    """Everything of the string that evolves in a run, explicit: linear state and
    bit/effect memory (a named tuple, as ``BitContext``: several are built a step)."""

    x: np.ndarray  # linear state (dynamic node speeds, element twists, PI integral)
    omega_bit_rad_s: float
    alpha_rad_s2: float
    phi_bit_rad: float
    stuck: bool
    z_law: State
    z_eff: tuple[State, ...]


class BitLaw(NamedTuple):
    """The bit's law and effects evaluated at the start of a step, before its free
    prediction is known: the context, the static torque and, for a slipping bit, the
    kinetic torque linearized about its speed (sign, speed, torque, slope); a stuck bit
    takes its direction from the hold torque, so that part waits for ``bit_torque``."""

    ctx: BitContext
    t_static: float
    slip: tuple[float, float, float, float] | None


class BitLoad(NamedTuple):
    """What the bit bore over one step."""

    tob_nm: float  # bit torque held over the step
    wob_n: float  # WOB the bit saw (after effects)


class Stepper:
    """One model on one rig at a fixed step: ``step(state, inputs) -> (state, output)``.

    The object is built once (it discretizes the string) and never changes; all that
    evolves is in the ``StringState`` it is handed, so callers such as a filter can propagate
    many states through the same stepper.
    """

    def __init__(self, chain: LumpedChain, model: Model, dt_s: float) -> None:
        self.chain = chain
        self.model = model
        self.dt_s = dt_s
        self.effects = tuple(e.bind(chain) for e in model.effects)
        extra_cg = np.zeros(chain.n_nodes)
        for e in self.effects:
            cg = e.ground_damping_nms_rad(chain)
            if cg is not None:
                extra_cg = extra_cg + cg
        self.extra_cg = extra_cg
        self.lin = build_linear(chain, model.top_boundary, model.top_drive_pi(), extra_cg)
        self.hooks = _Hooks.of(self.effects)
        self.bit = _Bit(model, self.hooks)
        self.disc = discretize(self.lin, dt_s, with_nodes=bool(self.hooks.nodes))
        self.bit_gain = -float(self.disc.g_tob[self.lin.bit_index])
        self.stick_band_rad_s = float(model.law.stick_band_rad_s)
        self._stateful = bool(self.hooks.stateful) or model.law.state_size > 0
        self._bit_depth_m = chain.bit_depth_m

    def node_torques(
        self, t_s: float, x: np.ndarray, u: float, z_eff: tuple[State, ...]
    ) -> np.ndarray:
        omega_nodes = self.lin.omega_x @ x + self.lin.omega_u * u
        total = np.zeros(self.chain.n_nodes)
        for i, e in self.hooks.nodes:
            total += e.node_torques_nm(t_s, omega_nodes, z_eff[i])
        return total

    def rest_state(self) -> StringState:
        z_eff = tuple(e.initial_state() for e in self.effects)
        return StringState(
            np.zeros(self.lin.n_states), 0.0, 0.0, 0.0, True, self.model.law.initial_state(), z_eff
        )

    def steady_state(self, top: float, wob_n: float) -> tuple[StringState, float]:
        """Steady rotation at speed ``top`` and its torque on bit: the pre-twist carries the
        torques below each element (for a torque-driven top, steady rest)."""
        rest = self.rest_state()
        omega = float(top) if self.lin.top_mode != TORQUE else 0.0
        ctx = self.bit.context(
            BitContext(
                0.0, omega, 0.0, wob_n, 0.0, self.chain.bit_depth_m, self.chain.bit_radius_m
            ),
            rest.z_eff,
        )
        tob = self.bit.kinetic(ctx, omega, rest.z_law, rest.z_eff) if omega != 0.0 else 0.0
        n = self.chain.n_nodes
        resist = np.zeros(n)
        for i, e in self.hooks.nodes:
            resist += e.node_torques_nm(0.0, np.full(n, omega), rest.z_eff[i])
        resist += (np.asarray(self.chain.ground_damping_nms_rad) + self.extra_cg) * omega
        resist[-1] += tob
        # torque carried by element e = resisting torque of all nodes below it
        carried = np.cumsum(resist[::-1])[::-1][1:]
        x = np.zeros(self.lin.n_states)
        first = 0 if self.lin.top_mode in (TORQUE, PI) else 1
        x[: n - first] = omega
        tw = self.lin.twist_index
        x[tw : tw + n - 1] = carried / self.chain.stiffness_nm_rad
        if self.lin.top_mode == PI:
            ki = float(self.lin.motor_torque_x[self.lin.pi_index])
            x[self.lin.pi_index] = (carried[0] + resist[0]) / ki
        return StringState(x, omega, 0.0, 0.0, omega == 0.0, rest.z_law, rest.z_eff), tob

    def free_prediction(self, s: StringState, t_s: float, u0: float, u1: float) -> np.ndarray:
        """The linear state at the end of a step from ``t_s`` with no bit torque (top
        input ramping from u0 to u1, distributed torques held)."""
        disc = self.disc
        x = disc.ad @ s.x
        x += disc.g_u0 * u0
        x += disc.g_u1 * (u1 - u0)
        if self.hooks.nodes:
            x += disc.g_nodes @ self.node_torques(t_s, s.x, u0, s.z_eff)
        return x

    def bit_law(self, s: StringState, t_s: float, wob_n: float) -> BitLaw:
        """The law and effects at the start of a step from ``s`` (``BitLaw``)."""
        bit = self.bit
        omega = s.omega_bit_rad_s
        z_law, z_eff = s.z_law, s.z_eff
        ctx = bit.context(
            BitContext(
                t_s,
                omega,
                s.alpha_rad_s2,
                wob_n,
                s.phi_bit_rad,
                self._bit_depth_m,
                self.chain.bit_radius_m,
            ),
            z_eff,
        )
        t_static = bit.static(ctx, z_law, z_eff)
        slip = None if s.stuck else self._linearized(ctx, math.copysign(1.0, omega), omega, s)
        return BitLaw(ctx, t_static, slip)

    def _linearized(
        self, ctx: BitContext, sgn: float, w0: float, s: StringState
    ) -> tuple[float, float, float, float]:
        """Kinetic torque about ``w0`` in the direction ``sgn``: (sgn, w0, T0, slope)."""
        t0 = self.bit.kinetic(ctx, w0, s.z_law, s.z_eff)
        h = probe_rad_s(w0)
        t1 = self.bit.kinetic(ctx, w0 + sgn * h, s.z_law, s.z_eff)
        return sgn, w0, t0, clipped_slope(t0, t1, sgn, h, self.bit_gain)

    def bit_torque(
        self, s: StringState, w_free: float, t_s: float, wob_n: float, law: BitLaw | None = None
    ) -> tuple[float, float, BitContext]:
        """Bit torque held over the step, bit speed at its end and the bit's context, given
        the free prediction ``w_free`` of the bit speed (module doc: hold, implicit slip).
        ``law``: the step's ``bit_law`` when the caller has it (a filter's Jacobian takes
        several free predictions from one start)."""
        b = self.bit_gain
        if law is None:
            law = self.bit_law(s, t_s, wob_n)
        ctx, t_static = law.ctx, law.t_static
        t_hold = w_free / b
        if s.stuck and abs(t_hold) <= t_static:
            return t_hold, 0.0, ctx
        if law.slip is not None:
            sgn, w0, t0, slope = law.slip
        else:  # breaking away: the hold torque gives the direction
            sgn = math.copysign(1.0, t_hold)
            sgn, w0, t0, slope = self._linearized(ctx, sgn, sgn * self.stick_band_rad_s, s)
        torque, w_new = implicit_slip(w_free, b, t_hold, t_static, sgn, w0, t0, slope)
        return torque, w_new, ctx

    def step(
        self, s: StringState, t_s: float, u0: float, u1: float, wob_n: float
    ) -> tuple[StringState, BitLoad]:
        """Advance one step from ``t_s``: top input ramps from u0 to u1, WOB held."""
        return self.finish_step(s, self.free_prediction(s, t_s, u0, u1), t_s, wob_n)

    def finish_step(
        self, s: StringState, x: np.ndarray, t_s: float, wob_n: float, law: BitLaw | None = None
    ) -> tuple[StringState, BitLoad]:
        """The step from ``t_s`` given its free prediction ``x`` (``free_prediction``; taken
        over and completed in place): bit torque, bit state and memory at its end."""
        dt = self.dt_s
        ib = self.lin.bit_index
        torque, w_new, ctx = self.bit_torque(s, float(x[ib]), t_s, wob_n, law)
        x += self.disc.g_tob * torque
        x[ib] = w_new
        omega = s.omega_bit_rad_s
        z_law, z_eff = s.z_law, s.z_eff
        alpha = (w_new - omega) / dt
        phi = s.phi_bit_rad + 0.5 * (omega + w_new) * dt
        if self._stateful:
            ctx_end = BitContext(t_s + dt, w_new, alpha, ctx.wob_n, phi, ctx.depth_m, ctx.radius_m)
            if self.model.law.state_size > 0:
                z_law = self.model.law.advance(ctx, w_new, z_law, dt)
            if self.hooks.stateful:
                eff = list(z_eff)
                for i, e in self.hooks.stateful:
                    eff[i] = e.advance(ctx_end, w_new, eff[i], dt)
                z_eff = tuple(eff)
        state = StringState(x, w_new, alpha, phi, w_new == 0.0, z_law, z_eff)
        return state, BitLoad(torque, ctx.wob_n)


def simulate(
    chain: LumpedChain,
    model: Model,
    drive: Drive,
    *,
    duration_s: float,
    dt_s: float = 0.005,
    start: str = "rest",
    record_every: int = 1,
    compiled: bool | None = None,
) -> SimResult:
    """Run ``model`` on ``chain`` under ``drive`` for ``duration_s`` with a fixed step.

    ``compiled``: step in the compiled loop (``twin.sim.kernel``), which every part of the
    model must have a form for; False steps in Python (the reference the compiled loop is
    tested against); None (default) compiles where it can and otherwise steps in Python
    with a one-line notice naming the part.
    """
    if start not in STARTS:
        raise SimulationError(f"start must be one of {', '.join(STARTS)}, got {start!r}")
    if not (duration_s > 0 and math.isfinite(duration_s)):
        raise SimulationError(f"duration must be > 0 s, got {duration_s!r}")
    if record_every < 1:
        raise SimulationError(f"record_every must be >= 1, got {record_every!r}")
    if not (0 < dt_s <= min(duration_s, MAX_STEP_S)):
        raise SimulationError(
            f"step must be > 0 s and at most the duration {duration_s!r} s and "
            f"{MAX_STEP_S:g} s, got {dt_s!r}"
        )
    stepper = Stepper(chain, model, dt_s)
    n_steps = max(1, round(duration_s / dt_s))
    # the inputs at every step, then per record the state, TOB, WOB, stick flag and angle
    need = 8 * (3 * (n_steps + 1) + (n_steps // record_every + 1) * (stepper.lin.n_states + 4))
    if need > MAX_RECORD_BYTES:
        raise SimulationError(
            f"{duration_s:g} s at {dt_s:g} s steps would record {need / 2**30:.1f} GiB "
            f"(at most {MAX_RECORD_BYTES / 2**30:g} GiB): shorten the run, or record less often"
        )
    if stepper.lin.top_mode == TORQUE and not drive.is_series:
        raise SimulationError(
            "top boundary measured_torque needs a motor-torque series (Drive.series)"
        )
    t = np.arange(n_steps + 1) * dt_s
    u, wob = drive.sample(t, start)
    if np.any(wob < 0):
        raise SimulationError(f"WOB must be >= 0 N, got {float(wob.min())!r}")
    if start == "steady":
        state, tob0 = stepper.steady_state(float(u[0]), float(wob[0]))
    else:
        state, tob0 = stepper.rest_state(), 0.0

    n_rec = n_steps // record_every + 1
    xs = np.empty((n_rec, stepper.lin.n_states))
    tob_rec = np.empty(n_rec)
    wob_rec = np.empty(n_rec)
    stick_rec = np.empty(n_rec, dtype=bool)
    phi_rec = np.empty(n_rec)
    xs[0], tob_rec[0], wob_rec[0], stick_rec[0], phi_rec[0] = (
        state.x,
        tob0,
        wob[0],
        state.stuck,
        0.0,
    )
    program = _program(stepper, compiled)
    if program is not None:
        from twin.sim import kernel

        records = (xs, tob_rec, wob_rec, stick_rec, phi_rec)
        kernel.run_program(stepper, program, u, wob, record_every, state, records)
    else:
        step = stepper.step
        u_list = u.tolist()
        wob_list = wob.tolist()
        for k in range(n_steps):
            state, out = step(state, k * dt_s, u_list[k], u_list[k + 1], wob_list[k])
            if (k + 1) % record_every == 0:
                r = (k + 1) // record_every
                xs[r] = state.x
                tob_rec[r] = out.tob_nm
                wob_rec[r] = out.wob_n
                stick_rec[r] = state.stuck
                phi_rec[r] = state.phi_bit_rad
    if not np.all(np.isfinite(xs)):
        raise SimulationError("simulation produced a non-finite state")
    idx = np.arange(n_rec) * record_every
    return _result(
        chain,
        stepper.lin,
        t[idx],
        u,
        idx,
        xs,
        tob_rec,
        wob_rec,
        stick_rec,
        phi_rec,
        dt_s,
        stepper.extra_cg,
        tuple(e.name for e in stepper.effects),
    )


def _program(stepper: Stepper, compiled: bool | None) -> Any:
    """The compiled program of the run (``twin.sim.kernel.Program``), or None to step in
    Python. The kernel module is imported only here: numba costs a third of a second to
    import, which commands that never simulate should not pay."""
    if compiled is None and os.environ.get(LOOP_ENV) == "python":
        compiled = False
    if compiled is False:
        return None
    from twin.sim import kernel

    program, missing = kernel.program_for(stepper)
    if program is None:
        if compiled:
            raise SimulationError(f"{missing} has no compiled form; run with compiled=False")
        kernel.notice_fallback(missing)
    return program


def _result(
    chain: LumpedChain,
    lin: LinearString,
    t: np.ndarray,
    u_all: np.ndarray,
    idx: np.ndarray,
    xs: np.ndarray,
    tob: np.ndarray,
    wob: np.ndarray,
    stick: np.ndarray,
    phi: np.ndarray,
    dt_s: float,
    extra_cg: np.ndarray,
    effect_names: tuple[str, ...],
) -> SimResult:
    u = u_all[idx]
    omega_nodes = lin.node_speeds(xs, u)
    c = chain.damping_matrix_nms_rad
    k = chain.stiffness_nm_rad
    tw = lin.twist_index
    ne = chain.n_elements
    surface = k[0] * xs[:, tw] + omega_nodes @ c[0]
    downhole = k[-1] * xs[:, tw + ne - 1] - omega_nodes @ c[-1]
    cg0 = float(chain.ground_damping_nms_rad[0] + extra_cg[0])
    if lin.top_mode == KINEMATIC:
        du = np.gradient(u_all, dt_s)[idx]
        motor = chain.inertia_kg_m2[0] * du + surface + cg0 * u
    else:
        motor = xs @ lin.motor_torque_x + lin.motor_torque_u * u
    return SimResult(
        t_s=t,
        omega_top_rad_s=omega_nodes[:, 0],
        omega_bit_rad_s=omega_nodes[:, -1],
        surface_torque_nm=surface,
        motor_torque_nm=motor,
        tob_nm=tob,
        downhole_torque_nm=downhole,
        twist_rad=xs[:, tw : tw + ne].sum(axis=1),
        wob_n=wob,
        stick=stick,
        phi_bit_rad=phi,
        effects_active=effect_names,
    )


def compile_kernel() -> None:
    """Compile the simulator's loop (``twin.sim.kernel``) into its cache now; ``make`` runs
    it at install. One short run of a two-node string: its argument types are those of
    every run."""
    chain = parse_rig(
        "name: warm-up\nlumped: {inertias: [2.0, 1.0], stiffness: [50.0], damping: [0.5]}\n"
        "bit: {diameter: 0.2}\n"
    )
    model = parse_model("top_boundary: measured_speed\nbit_rock: {law: coulomb}")
    simulate(chain, model, Drive.constant(10.0, 100.0), duration_s=0.1, compiled=True)
