"""The twin's filter: an extended Kalman filter (filterpy) on the lumped string, fed by
asynchronous surface and downhole samples through a small reorder window.

Why an EKF (``filterpy.kalman.predict`` on a Stepper-propagated mean, the Joseph-form
update sharing its innovation covariance with the NIS): the
linear string is exact and linear (``Ad``), every measurement is linear in the state, and
the only nonlinearity is the bit torque, a function of three scalars (see
``twin.estimate.process``). The Jacobian therefore costs four extra bit-torque evaluations
of the Stepper (one extra linear step), while an unscented filter would need 2n+1 = 57
steps per step on the field rig (too slow for 20x real time) and its sigma points would
straddle the stick/slip switch anyway. A plain
``KalmanFilter`` would lose the stick phases the issue asks to predict through.

The step is pure: ``step(state, message) -> (state, outputs)``. Messages are
``replay.codec.Message`` of topic ``surface`` or ``downhole``; times are seconds from the
first message on the surface clock (the downhole clock is mapped onto it with the
configured offset and drift). A message is held in the reorder window until every live
stream has reached its time or it is ``reorder_window_s`` older than the newest message;
one older than the filter's time is stale and dropped (counted). The filter runs on a
fixed grid of ``dt_s``: a sample is applied at the nearest grid time not before the
filter's time.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any, NamedTuple, TypeVar

import numpy as np
from filterpy.kalman import predict
from scipy.linalg.lapack import dposv

from replay.channels import SETPOINT, from_clock, modelled, signal, top_speed_reference_rpm
from replay.codec import Message
from replay.units import RAD_S_PER_RPM
from twin.estimate import EstimationError
from twin.estimate.process import ProcessModel
from twin.physics.base import BitContext
from twin.sim.linear import KINEMATIC, TORQUE
from twin.sim.simulator import StepState

T = TypeVar("T")

SURFACE = "surface"
DOWNHOLE = "downhole"
FUSED = "fused"
SURFACE_ONLY = "surface-only"

# Fields of each stream and the model channel each one measures (SI conversion factor),
# from the channel table.
MEASURED: dict[str, tuple[tuple[str, str, float], ...]] = {
    stream: tuple((s.field, s.channel or "", s.si_factor) for s in modelled(stream))
    for stream in (SURFACE, DOWNHOLE)
}
MEASURED_SIGNALS = (*modelled(SURFACE), *modelled(DOWNHOLE))
# A stick-slip cycle lasts about four torsional travel times; resolving its stick and slip
# phases from surface data needs about ten samples per cycle.
RESOLVE_FRACTION_OF_TRAVEL = 0.4


@dataclass(frozen=True)
class FilterConfig:
    """Tuning of the filter (dimensionless fractions refer to the reference speed and
    torque of the run: the surface speed and the model's static bit torque)."""

    dt_s: float = 0.01
    element_length_m: float = 400.0
    reorder_window_s: float = 0.5
    fused_timeout_s: float = 0.5  # fused while a downhole update is at most this old
    use_downhole: bool = True
    downhole_clock_offset_s: float = 0.0  # downhole clock minus surface clock at t0
    downhole_clock_drift_ppm: float = 0.0
    wob_default_n: float | None = None  # when no stream carries WOB
    q_bit_torque: float = 0.0085  # white torque at the bit per sqrt(s), of T_ref
    q_speed: float = 0.02  # white node speed per sqrt(s), of the reference speed
    q_scale: float = 0.02  # random walk of the torque scale per sqrt(s)
    q_offset: float = 0.005  # random walk of the torque offset per sqrt(s), of T_ref
    p0_scale: float = 0.3
    p0_offset: float = 0.05
    # modelling error of every torque channel, of T_ref: what the law and effects get
    # wrong, and on top of it (root sum of squares) what a lumping coarser than the rig's
    # adds: at 400 m the 4th to 6th modes of the string are 2-7 % low, which the sharp
    # torque waves of a breakaway excite
    model_error: float = 0.1
    lumping_error: float = 0.11
    model_error_speed: float = 0.005  # of the reference speed
    # The coarse bottom element lumps far more inertia at the bit than the sub has below
    # it, so the model's downhole torque differs from the sub's by about J alpha.
    model_error_downhole_torque: float = 0.3
    # sensor noise std (SI) by "topic.field" (or another name of the channel table)
    noise: Mapping[str, float] = field(default_factory=dict)
    nis_window: int = 100
    nis_reinit_factor: float = 8.0  # re-initialize when the windowed mean NIS > this x dof

    def __post_init__(self) -> None:
        for name in ("dt_s", "element_length_m", "nis_reinit_factor"):
            if not getattr(self, name) > 0:
                raise EstimationError(
                    f"filter setting {name} must be > 0, got {getattr(self, name)!r}"
                )
        if self.reorder_window_s < 0:
            raise EstimationError(f"reorder window must be >= 0 s, got {self.reorder_window_s!r}")
        for key in self.noise:
            signal(key, MEASURED_SIGNALS, "measured signal in the filter's noise")


class Sample(NamedTuple):
    """A message on the filter's clock: stream, time (s from t0) and SI values (the
    filter's per-message records are named tuples: built several times a message)."""

    stream: str
    t_s: float
    t_ns: int  # the message's own stamp
    values: Mapping[str, float]  # channel -> SI value (measured channels)
    u: float | None  # top input carried (surface)
    wob_n: float | None


class Innovation(NamedTuple):
    nis: float
    dof: int
    nis_mean: float
    window_n: int


@dataclass(frozen=True)
class BitEstimate:
    """The filter's estimate at a surface sample."""

    t_ns: int
    bit_rpm: float
    bit_rpm_std: float
    tob_nm: float
    tob_nm_std: float
    mode: str
    innovation: Innovation
    sensors: Mapping[str, Innovation]
    resolved: bool
    reinitialized: bool


class StepRecord(NamedTuple):
    """One grid step as the smoother needs it: prior, Jacobian into it, final posterior,
    and the surface samples (their stamps) applied there."""

    k: int
    x_prior: np.ndarray
    p_prior: np.ndarray
    f: np.ndarray  # from step k-1 into step k
    x_post: np.ndarray
    p_post: np.ndarray
    tob_nm: float
    tob_grad: np.ndarray
    mode: str
    surface_t_ns: tuple[int, ...]
    # the bit speed's spread between samples when the surface rate cannot resolve
    # stick-slip, for the smoothed estimate's variance (``bit_variance``)
    bit_var_unresolved: float = 0.0


@dataclass(frozen=True)
class Outputs:
    estimates: tuple[BitEstimate, ...] = ()
    records: tuple[StepRecord, ...] = ()
    events: tuple[str, ...] = ()  # "stale_downhole", "reinit: ...", ...


@dataclass(frozen=True)
class _Window:
    """Moving window of NIS values of one sensor (its array never changed in place)."""

    values: np.ndarray = field(default_factory=lambda: np.empty(0))
    dof: int = 0
    mean: float = 0.0  # of ``values`` (0 when empty)

    def add(self, nis: float, dof: int, n: int) -> _Window:
        values = np.concatenate((self.values, (nis,)))[-n:]
        # np.mean's pairwise sum and division, without its dispatch
        return _Window(values, dof, float(np.add.reduce(values)) / len(values))


_NO_WINDOW = _Window()


@dataclass(frozen=True)
class FilterState:
    """Everything that evolves in the filter."""

    t0_ns: int | None = None
    k: int = 0  # grid index of the current estimate
    started: bool = False
    xa: np.ndarray | None = None
    p: np.ndarray | None = None
    aux: StepState | None = None
    # prior and Jacobian of the current grid step, kept for its StepRecord
    x_prior: np.ndarray | None = None
    p_prior: np.ndarray | None = None
    f: np.ndarray | None = None
    tob_nm: float = 0.0
    tob_grad: np.ndarray | None = None  # TOB of the last step against the state before it
    tob_p: np.ndarray | None = None  # covariance of the state before the last step
    u: float = 0.0
    wob_n: float | None = None
    wob_from_surface: bool = False
    surface_at_k: tuple[int, ...] = ()
    pending: tuple[Sample, ...] = ()
    newest_s: dict[str, float] = field(default_factory=dict)
    last_downhole_s: float = -math.inf
    surface_interval_s: float | None = None
    last_surface_s: float | None = None
    # mean of each predicted channel along the trajectory since that stream's last sample
    acc: dict[str, tuple[int, np.ndarray, np.ndarray]] = field(default_factory=dict)
    nis: dict[str, _Window] = field(default_factory=dict)
    last_nis: tuple[float, int] = (0.0, 0)
    # spread (variance) of the predicted bit speed since the previous surface sample
    bit_spread: float = 0.0
    reinits: int = 0
    t_ref_nm: float = 1.0
    w_ref_rad_s: float = 1.0

    def evolve(self, **changes: Any) -> FilterState:
        """This state with ``changes``: ``dataclasses.replace`` without its per-field
        machinery (no ``__post_init__`` to run), as every message makes several."""
        if not changes.keys() <= _STATE_FIELDS:
            raise TypeError(f"FilterState has no field {sorted(changes.keys() - _STATE_FIELDS)}")
        new = object.__new__(FilterState)
        new.__dict__.update(self.__dict__, **changes)
        return new


_STATE_FIELDS = frozenset(f.name for f in fields(FilterState))


class Filter:
    """The filter of one model on one rig: settings and process model, no mutable state
    (beside a cache of constants derived from them)."""

    def __init__(self, process: ProcessModel, config: FilterConfig, lumped: bool = False) -> None:
        """``lumped``: the process model's chain is coarser than the rig's."""
        self.process = process
        self.config = config
        self.n = process.n
        self.ib = process.bit_index
        self.travel_s = process.travel_time_s()
        self._g_tob = process.stepper.disc.g_tob
        self._g_u = process.stepper.disc.g_u0
        n_dyn = process.lin.twist_index
        self._speed_rows = np.arange(n_dyn)
        # shape of the white bit-torque noise after the step (``_q``)
        nx = process.n_x
        self._gg = np.zeros((self.n, self.n))
        self._gg[:nx, :nx] = np.outer(self._g_tob, self._g_tob)
        # per (stream, channel): sensor variance and the modelling-error fraction with
        # whether it refers to the reference speed (else the reference torque)
        c = config
        sensor_std = {signal(k).channel: float(v) for k, v in c.noise.items()}
        self._noise: dict[tuple[str, str], tuple[float, float, bool]] = {}
        for stream, measured in MEASURED.items():
            for _, channel, _ in measured:
                sensor = sensor_std.get(channel, 0.0)
                if channel.endswith("speed"):
                    model = (c.model_error_speed, True)
                elif channel == "downhole_torque":
                    model = (c.model_error_downhole_torque, False)
                else:
                    model = (math.hypot(c.model_error, c.lumping_error * lumped), False)
                self._noise[stream, channel] = (sensor**2, *model)
        self._measured_cache: dict[tuple[str, tuple[str, ...]], tuple[np.ndarray, ...]] = {}
        # noise of the last reference speed and torque seen, per channel set and for the
        # process (they change only while the top speed first rises)
        self._noise_memo = _LastCall()
        self._q_memo = _LastCall()

    # ----------------------------------------------------------------- messages

    def sample(self, msg: Message, t0_ns: int) -> Sample | None:
        """A message as the filter sees it, or None for a stream it does not use."""
        stream = msg.topic
        if stream == DOWNHOLE and not self.config.use_downhole:
            return None
        if stream not in MEASURED:
            return None
        t = (msg.t_ns - t0_ns) / 1e9
        if stream == DOWNHOLE:
            c = self.config
            t = from_clock(t, c.downhole_clock_offset_s, c.downhole_clock_drift_ppm)
        values = {}
        for fname, channel, factor in MEASURED[stream]:
            v = msg.get(fname)
            if v is not None and channel in self.process.channels:
                values[channel] = float(v) * factor
        u = None
        if stream == SURFACE:
            name = self.process.input_name()
            raw = top_speed_reference_rpm(msg.fields) if name == SETPOINT.field else msg.get(name)
            if raw is not None:
                u = float(raw) * (RAD_S_PER_RPM if name.endswith("rpm") else 1.0)
            if self.process.top_mode == KINEMATIC:
                values.pop("top_speed", None)  # the input, not a measurement
        wob = msg.get("wob_n")
        return Sample(stream, t, msg.t_ns, values, u, None if wob is None else float(wob))

    def initial_state(self) -> FilterState:
        return FilterState()

    def step(self, state: FilterState, msg: Message) -> tuple[FilterState, Outputs]:
        """Take one message: buffer it and process whatever the reorder window releases."""
        if state.t0_ns is None:
            if msg.topic != SURFACE:
                return state, Outputs(events=(f"before_surface_{msg.topic}",))
            state = state.evolve(t0_ns=msg.t_ns)
        s = self.sample(msg, state.t0_ns)  # type: ignore[arg-type]
        if s is None:
            return state, Outputs()
        newest = dict(state.newest_s)
        newest[s.stream] = max(newest.get(s.stream, -math.inf), s.t_s)
        if state.started and s.t_s < self._grid_t(state.k) - 0.5 * self.config.dt_s:
            return state.evolve(newest_s=newest), Outputs(events=(f"stale_{s.stream}",))
        i = bisect.bisect_right(state.pending, (s.t_s, s.stream), key=_order)
        pending = (*state.pending[:i], s, *state.pending[i:])
        state = state.evolve(pending=pending, newest_s=newest)
        return self._release(state, flush=False)

    def flush(self, state: FilterState) -> tuple[FilterState, Outputs]:
        """Process everything still in the reorder window and hand over the current grid
        step's record too (end of the data)."""
        state, out = self._release(state, flush=True)
        if not state.started:
            return state, out
        return state, replace(out, records=(*out.records, self._record(state)))

    def _release(self, state: FilterState, flush: bool) -> tuple[FilterState, Outputs]:
        estimates: list[BitEstimate] = []
        records: list[StepRecord] = []
        events: list[str] = []
        window = self.config.reorder_window_s
        while state.pending:
            head = state.pending[0]
            newest = max(state.newest_s.values())
            live = [t for name, t in state.newest_s.items() if t >= newest - window]
            if not (flush or head.t_s <= newest - window or all(t >= head.t_s for t in live)):
                break
            state = state.evolve(pending=state.pending[1:])
            state, est, recs, ev = self._apply(state, head)
            records += recs
            events += ev
            if est is not None:
                estimates.append(est)
        return state, Outputs(tuple(estimates), tuple(records), tuple(events))

    # ----------------------------------------------------------------- filtering

    def _grid_t(self, k: int) -> float:
        return k * self.config.dt_s

    def _initialize(self, state: FilterState, s: Sample) -> FilterState:
        wob = self._wob(state, s)
        # a re-initialization on a downhole sample keeps the last surface input
        u = s.u if s.u is not None else state.u
        xa, aux = self._start(s, u, wob)
        t_ref = self._static_torque(aux, wob)
        w_ref = max(self._top_speed(s), abs(u) if self.process.top_mode != TORQUE else 0.0, 1.0)
        w_ref = max(w_ref, state.w_ref_rad_s)
        p = self._p0(t_ref, w_ref)
        return state.evolve(
            started=True,
            xa=xa,
            p=p,
            aux=aux,
            x_prior=xa,
            p_prior=p,
            f=np.eye(self.n),
            tob_grad=np.zeros(self.n),
            tob_p=p,
            u=u,
            wob_n=wob,
            t_ref_nm=t_ref,
            w_ref_rad_s=w_ref,
            acc={},
            nis={},
        )

    def _top_speed(self, s: Sample) -> float:
        """The top speed a surface sample gives (its input or its measured speed)."""
        if s.u is not None and self.process.top_mode != TORQUE:
            return abs(s.u)
        return abs(s.values.get("top_speed", 0.0))

    def _start(self, s: Sample, u: float, wob_n: float) -> tuple[np.ndarray, StepState]:
        """At rest or in steady rotation at ``u``: whichever predicts the first sample's
        channels better (a set point just above zero on a string still at rest, or a
        log that starts while drilling)."""
        proc = self.process
        rest = proc.initial(u, wob_n, moving=False)
        if abs(u) <= 1e-3 or proc.top_mode == TORQUE:
            return rest
        steady = proc.initial(u, wob_n, moving=True)
        names = tuple(s.values)  # ``sample`` keeps the channels the model has
        if not names:
            return steady
        t_ref = self._static_torque(steady[1], wob_n)
        var = _channel_var(self._measured(s.stream, names), max(abs(u), 1.0), t_ref)
        z = np.array([s.values[c] for c in names])

        def misfit(xa: np.ndarray) -> float:
            return float(np.sum((z - proc.predicted(xa, u, names)) ** 2 / var))

        return steady if misfit(steady[0]) <= misfit(rest[0]) else rest

    def _static_torque(self, aux: StepState, wob_n: float) -> float:
        st = self.process.stepper
        ctx = BitContext(0.0, 0.0, 0.0, wob_n, 0.0, st.chain.bit_depth_m, st.chain.bit_radius_m)
        ctx = st.bit.context(ctx, list(aux.z_eff))
        return max(st.bit.static(ctx, aux.z_law, list(aux.z_eff)), 1e-9)

    def _p0(self, t_ref: float, w_ref: float) -> np.ndarray:
        c, proc = self.config, self.process
        n_dyn = proc.lin.twist_index
        p = np.zeros(self.n)
        p[:n_dyn] = (0.05 * w_ref) ** 2
        k = proc.chain.stiffness_nm_rad
        ne = proc.chain.n_elements
        p[n_dyn : n_dyn + ne] = (0.2 * t_ref / k) ** 2
        if proc.lin.pi_index >= 0:
            ki = float(proc.lin.motor_torque_x[proc.lin.pi_index])
            p[proc.lin.pi_index] = (0.2 * t_ref / ki) ** 2
        p[proc.i_scale] = c.p0_scale**2
        p[proc.i_offset] = (c.p0_offset * t_ref) ** 2
        return np.diag(p)

    def _wob(self, state: FilterState, s: Sample) -> float:
        if s.wob_n is not None and (s.stream == SURFACE or state.wob_n is None):
            return s.wob_n
        if state.wob_n is not None:
            return state.wob_n
        if self.config.wob_default_n is not None:
            return self.config.wob_default_n
        raise EstimationError(
            "no stream carries wob_n and no default WOB is set (FilterConfig.wob_default_n)"
        )

    def _q(self, state: FilterState) -> tuple[np.ndarray, np.ndarray]:
        """Process noise entering before the step (diagonal: node speeds, scale, offset;
        a held bit absorbs it) and after it (white bit torque: what the law gets wrong,
        also whether the bit is held at all, so a measured bit speed can break a wrong
        stick). Neither array is to be changed in place (they are reused)."""
        return self._q_memo(None, (state.w_ref_rad_s, state.t_ref_nm), self._q_of)

    def _q_of(self, w_ref_rad_s: float, t_ref_nm: float) -> tuple[np.ndarray, np.ndarray]:
        c, dt, proc = self.config, self.config.dt_s, self.process
        before = np.zeros(self.n)
        before[self._speed_rows] = (c.q_speed * w_ref_rad_s) ** 2 * dt
        before[proc.i_scale] = c.q_scale**2 * dt
        before[proc.i_offset] = (c.q_offset * t_ref_nm) ** 2 * dt
        after = self._gg * (c.q_bit_torque * t_ref_nm) ** 2 / dt
        return np.diag(before), after

    def _mode(self, state: FilterState, t_s: float) -> str:
        fused = t_s - state.last_downhole_s <= self.config.fused_timeout_s
        return FUSED if fused else SURFACE_ONLY

    def _record(self, state: FilterState) -> StepRecord:
        return StepRecord(
            k=state.k,
            x_prior=state.x_prior,  # type: ignore[arg-type]
            p_prior=state.p_prior,  # type: ignore[arg-type]
            f=state.f,  # type: ignore[arg-type]
            x_post=state.xa,  # type: ignore[arg-type]
            p_post=state.p,  # type: ignore[arg-type]
            tob_nm=state.tob_nm,
            tob_grad=state.tob_grad,  # type: ignore[arg-type]
            mode=self._mode(state, self._grid_t(state.k)),
            surface_t_ns=state.surface_at_k,
            bit_var_unresolved=0.0 if self.resolves(state) else state.bit_spread,
        )

    def _predict_to(
        self, state: FilterState, k_target: int, u_target: float
    ) -> tuple[FilterState, list[StepRecord]]:
        """Grid steps up to ``k_target``; the input ramps linearly to ``u_target``."""
        records: list[StepRecord] = []
        n_steps = k_target - state.k
        if n_steps <= 0:
            # a sample on the current step (after another stream's there): its input holds
            return state.evolve(u=u_target), records
        q_before, q_after = self._q(state)
        acc = dict(state.acc)
        u_prev = state.u
        for i in range(n_steps):
            records.append(self._record(state))
            u0 = u_prev + (u_target - u_prev) * i / n_steps
            u1 = u_prev + (u_target - u_prev) * (i + 1) / n_steps
            xa, aux, f, tob, grad = self.process.propagate(
                state.xa,  # type: ignore[arg-type]
                state.aux,  # type: ignore[arg-type]
                self._grid_t(state.k),
                u0,
                u1,
                state.wob_n,  # type: ignore[arg-type]
            )
            p_old = state.p
            p_in = p_old + q_before  # type: ignore[operator]
            # F's bit row is zero in stick: the hold torque takes up the noise before it
            _, p = predict(state.xa, p_in, f, q_after)
            acc = _accumulate(acc, self.process, xa, u1)
            state = state.evolve(
                k=state.k + 1,
                xa=xa,
                p=p,
                aux=aux,
                x_prior=xa,
                p_prior=p,
                f=f,
                tob_nm=tob,
                tob_grad=grad,
                tob_p=p_old,
                surface_at_k=(),
            )
        return state.evolve(u=u_target, acc=acc), records

    def _apply(
        self, state: FilterState, s: Sample
    ) -> tuple[FilterState, BitEstimate | None, list[StepRecord], list[str]]:
        """Predict to a released sample and update with it."""
        events: list[str] = []
        if not state.started:
            if s.wob_n is not None:
                state = state.evolve(wob_n=s.wob_n, wob_from_surface=s.stream == SURFACE)
            if s.stream != SURFACE:
                return state, None, [], [f"before_surface_{s.stream}"]
            if state.wob_n is None and self.config.wob_default_n is None:
                return state, None, [], ["no_wob"]
            state = self._initialize(state, s)
        if s.t_s < self._grid_t(state.k) - 0.5 * self.config.dt_s:
            return state, None, [], [f"stale_{s.stream}"]
        k_target = max(state.k, round(s.t_s / self.config.dt_s))
        u_target = s.u if s.u is not None else state.u
        if s.wob_n is not None and (s.stream == SURFACE or not self._surface_wob(state)):
            state = state.evolve(wob_n=s.wob_n, wob_from_surface=s.stream == SURFACE)
        state, records = self._predict_to(state, k_target, u_target)
        state, _nis, dof = self._update(state, s)
        if s.stream == DOWNHOLE and dof > 0:
            state = state.evolve(last_downhole_s=s.t_s)
        if s.stream == SURFACE:
            interval = state.surface_interval_s
            if state.last_surface_s is not None:
                d = s.t_s - state.last_surface_s
                interval = d if interval is None else 0.9 * interval + 0.1 * d
            state = state.evolve(
                last_surface_s=s.t_s,
                surface_interval_s=interval,
                # the run's reference speed: the surface speed once it is reached
                w_ref_rad_s=max(state.w_ref_rad_s, self._top_speed(s)),
                surface_at_k=(*state.surface_at_k, s.t_ns),
            )
        state, problem = self._health(state, s.stream)
        if problem:
            events.append(f"reinit: {problem}")
            state = self._reinitialize(state, s)
        est = self._estimate(state, s, bool(problem)) if s.stream == SURFACE else None
        return state, est, records, events

    def _surface_wob(self, state: FilterState) -> bool:
        return state.wob_from_surface

    def _update(self, state: FilterState, s: Sample) -> tuple[FilterState, float, int]:
        """Kalman update with the sample's channels (linear); returns its NIS and dof."""
        proc = self.process
        names = tuple(s.values)  # ``sample`` keeps the channels the model has
        count, mean, sq = state.acc.get(s.stream, (0, None, None))
        acc = dict(state.acc)
        acc.pop(s.stream, None)
        if s.stream == SURFACE and count and mean is not None:
            i_bit = proc.index["bit_speed"]
            m1, m2 = float(mean[i_bit]), float(sq[i_bit])
            spread = max(m2 / count - (m1 / count) ** 2, 0.0)
            state = state.evolve(bit_spread=spread)
        if not names:
            return state.evolve(acc=acc), 0.0, 0
        measured = self._measured(s.stream, names)
        rows, h, hu = measured[:3]
        z = np.array([s.values[c] for c in names])
        xa, p = state.xa, state.p
        r_diag = self._noise_memo(
            (s.stream, names),
            (state.w_ref_rad_s, state.t_ref_nm),
            lambda w_ref, t_ref: _channel_var(measured, w_ref, t_ref),
        )
        if count and mean is not None:
            # box-averaged channels: innovation against the mean along the trajectory since
            # the stream's last sample, and its spread added to the noise
            pred = mean[rows] / count
            var = sq[rows] / count - pred**2
            r_diag = r_diag + np.maximum(var, 0.0)
        else:
            pred = h @ xa + hu * state.u  # type: ignore[operator]
        y = z - pred
        ph = p @ h.T  # type: ignore[operator]
        s_mat = h @ ph
        s_mat.flat[:: len(names) + 1] += r_diag
        rhs = np.empty((len(names), self.n + 1))
        rhs[:, :-1] = ph.T
        rhs[:, -1] = y
        # one Cholesky solve (S is symmetric positive definite; LAPACK directly, as the
        # wrappers cost more than the solve at this size) gives the gain and the NIS, as
        # filterpy's update does, in Joseph form
        _, sol, info = dposv(s_mat, rhs)
        if info != 0:
            x_new, p_new, nis = xa, p, math.inf  # no update; the NIS check re-initializes
        else:
            k = sol[:, :-1].T
            nis = float(y @ sol[:, -1])
            x_new = xa + k @ y  # type: ignore[operator]
            # Joseph form (I - K H) P (I - K H)^T + K R K^T, each factor I - K H applied
            # as a rank-m update (H P = (P H^T)^T, P symmetric), the last two terms
            # joined: A - (A H^T - K R) K^T with A = (I - K H) P, R diagonal; 4 m n^2
            # operations instead of the 2 n^3 of two full products
            ikh_p = p - k @ ph.T
            p_new = ikh_p - (ikh_p @ h.T - k * r_diag) @ k.T
        x_new, aux = self._stick_projection(x_new, state.aux)  # type: ignore[arg-type]
        window = state.nis.get(s.stream, _NO_WINDOW).add(nis, len(names), self.config.nis_window)
        nis_all = dict(state.nis)
        nis_all[s.stream] = window
        state = state.evolve(
            xa=x_new, p=p_new, aux=aux, acc=acc, nis=nis_all, last_nis=(nis, len(names))
        )
        return state, nis, len(names)

    def _stick_projection(self, xa: np.ndarray, aux: StepState) -> tuple[np.ndarray, StepState]:
        """An update that takes the bit speed to or below zero puts it in stick (the bit
        drills forward; the Stepper decides at the next step whether it breaks away)."""
        w = float(xa[self.ib])
        stuck = w <= 0.0
        if stuck:
            xa = xa.copy()
            xa[self.ib] = 0.0
            w = 0.0
        a = aux
        return xa, StepState(a.x, w, a.alpha_rad_s2, a.phi_bit_rad, stuck, a.z_law, a.z_eff)

    def _measured(self, stream: str, names: tuple[str, ...]) -> tuple[np.ndarray, ...]:
        """For a set of channels of a stream: their rows in the channel maps, h_x, h_u,
        sensor variances and modelling-error fractions of the reference speed and torque
        (built once per set, as every update of the stream asks for the same)."""
        found = self._measured_cache.get((stream, names))
        if found is None:
            proc = self.process
            rows = np.array([proc.index[c] for c in names])
            noise = [self._noise[stream, c] for c in names]
            found = (
                rows,
                proc.h_all[rows],
                proc.hu_all[rows],
                np.array([v for v, _, _ in noise]),
                np.array([f if speed else 0.0 for _, f, speed in noise]),
                np.array([0.0 if speed else f for _, f, speed in noise]),
            )
            self._measured_cache[stream, names] = found
        return found

    def _health(self, state: FilterState, stream: str) -> tuple[FilterState, str]:
        """Finite covariance and NIS consistency; a problem names itself."""
        p = state.p
        # a sum is finite only when every term is (an overflow to inf is a failure too)
        if not math.isfinite(float(np.add.reduce(state.xa) + np.add.reduce(p, axis=None))):  # type: ignore[arg-type]
            return state, "non-finite state or covariance"
        if p.diagonal().min() < 0:  # type: ignore[union-attr]
            return state, "negative variance"
        w = state.nis.get(stream)
        n = self.config.nis_window
        if w is not None and len(w.values) >= n and w.mean > self.config.nis_reinit_factor * w.dof:
            return state, f"{stream} NIS mean {w.mean:.3g} over {n} updates > " + (
                f"{self.config.nis_reinit_factor:g} x dof {w.dof}"
            )
        return state, ""

    def _reinitialize(self, state: FilterState, s: Sample) -> FilterState:
        fresh = self._initialize(state.evolve(started=False), s)
        return fresh.evolve(reinits=state.reinits + 1, k=state.k)

    def _estimate(self, state: FilterState, s: Sample, reinit: bool) -> BitEstimate:
        xa, p = state.xa, state.p
        ib = self.ib
        tob_var = float(state.tob_grad @ state.tob_p @ state.tob_grad)  # type: ignore[operator]
        windows = {
            name: Innovation(float(w.values[-1]), w.dof, w.mean, len(w.values))
            for name, w in state.nis.items()
            if len(w.values)
        }
        own = windows.get(SURFACE, Innovation(0.0, 0, 0.0, 0))
        resolved = self.resolves(state)
        var = bit_variance(float(p[ib, ib]), 0.0 if resolved else state.bit_spread)  # type: ignore[index]
        return BitEstimate(
            t_ns=s.t_ns,
            bit_rpm=float(xa[ib]) / RAD_S_PER_RPM,  # type: ignore[index]
            bit_rpm_std=math.sqrt(var) / RAD_S_PER_RPM,
            tob_nm=state.tob_nm,
            tob_nm_std=math.sqrt(max(tob_var, 0.0)),
            mode=self._mode(state, s.t_s),
            innovation=own,
            sensors=windows,
            resolved=resolved,
            reinitialized=reinit,
        )

    def resolves(self, state: FilterState) -> bool:
        """Whether the surface rate can resolve stick-slip (about ten samples a cycle)."""
        interval = state.surface_interval_s
        return interval is None or interval <= RESOLVE_FRACTION_OF_TRAVEL * self.travel_s


class _LastCall:
    """Memo of a function of a few floats, per key: the value for the arguments of the
    key's last call (a filter's reference speed and torque settle early in a run)."""

    def __init__(self) -> None:
        self._last: dict[Any, tuple[tuple[float, ...], Any]] = {}

    def __call__(self, key: Any, args: tuple[float, ...], compute: Callable[..., T]) -> T:
        hit = self._last.get(key)
        if hit is None or hit[0] != args:
            hit = (args, compute(*args))
            self._last[key] = hit
        return hit[1]  # type: ignore[no-any-return]


def _channel_var(
    measured: tuple[np.ndarray, ...], w_ref_rad_s: float, t_ref_nm: float
) -> np.ndarray:
    """Noise variance of each channel of a ``Filter._measured`` set: the sensor's plus the
    modelling error, a fraction of the reference speed (speed channels) or torque (torque
    channels)."""
    *_, sensor_var, of_speed, of_torque = measured
    return sensor_var + (of_speed * w_ref_rad_s + of_torque * t_ref_nm) ** 2


def bit_variance(p_bit: float, spread: float) -> float:
    """Variance of a bit-speed estimate: the filter's (or smoother's) ``p_bit``, or, when
    the surface samples are too sparse to place the bit in its stick-slip cycle, the
    spread of the predicted bit speed between samples if that is larger. With the phase
    lost, the error about the prediction is as large as the cycle's own spread; the
    covariance already holds the part of that spread the filter accounts for, so the two
    are not added (on 1 Hz field logs, seeds 1-8, their sum gave a mean z^2 of 0.45-0.73,
    the larger of the two 0.65-1.02)."""
    return max(p_bit, spread, 0.0)


def _order(s: Sample) -> tuple[float, str]:
    return s.t_s, s.stream


def _accumulate(
    acc: dict[str, tuple[int, np.ndarray | None, np.ndarray | None]],
    proc: ProcessModel,
    xa: np.ndarray,
    u: float,
) -> dict[str, tuple[int, np.ndarray | None, np.ndarray | None]]:
    """Add the predicted channels at one grid step to every stream's running mean."""
    values = proc.h_all @ xa + proc.hu_all * u
    squares = values**2
    out = {}
    for stream in MEASURED:
        count, s1, s2 = acc.get(stream, (0, None, None))
        if s1 is None:
            out[stream] = (1, values.copy(), squares.copy())
        else:
            out[stream] = (count + 1, s1 + values, s2 + squares)  # type: ignore[operator]
    return out
