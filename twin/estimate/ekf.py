"""The twin's extended Kalman filter (filterpy) on the lumped string: start, predict over
the fixed grid of ``dt_s`` and update with a sample's channels.

Why an EKF (``filterpy.kalman.predict`` on a Stepper-propagated mean, the Joseph-form
update sharing its innovation covariance with the NIS): the
linear string is exact and linear (``Ad``), every measurement is linear in the state, and
the only nonlinearity is the bit torque, a function of three scalars (see
``twin.estimate.process``). The Jacobian therefore costs four extra bit-torque evaluations
of the Stepper (one extra linear step), while an unscented filter would need 2n+1 = 57
steps per step on the field rig (too slow for 20x real time) and its sigma points would
straddle the stick/slip switch anyway. A plain
``KalmanFilter`` would lose the stick phases the twin has to predict through.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from filterpy.kalman import predict
from scipy.linalg.lapack import dposv

from replay.channels import signal
from twin.estimate.config import FilterConfig
from twin.estimate.intake import MEASURED, SURFACE, Sample
from twin.estimate.process import ProcessModel
from twin.frozen import evolve
from twin.physics.base import BitContext
from twin.sim.linear import TORQUE
from twin.sim.simulator import StringState

T = TypeVar("T")

# per stream: count, sum and sum of squares of the predicted channels (``_accumulate``)
Accumulated = dict[str, tuple[int, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class EkfState:
    """The filter's mean and covariance at grid step ``k`` and what moves them."""

    k: int  # grid index of the current estimate
    xa: np.ndarray
    p: np.ndarray
    aux: StringState
    # prior and Jacobian of the current grid step, kept for its GridStep
    x_prior: np.ndarray
    p_prior: np.ndarray
    f: np.ndarray
    tob_nm: float
    tob_grad: np.ndarray  # TOB of the last step against the state before it
    tob_p: np.ndarray  # covariance of the state before the last step
    u: float
    wob_n: float
    wob_from_surface: bool
    t_ref_nm: float
    w_ref_rad_s: float
    # mean of each predicted channel along the trajectory since that stream's last sample
    acc: Accumulated
    # spread (variance) of the predicted bit speed since the previous surface sample
    bit_spread: float
    surface_at_k: tuple[int, ...]  # stamps of the surface samples applied at step k


class Ekf:
    """The EKF of one process model: settings and constants derived from them, no
    mutable state (beside caches of those constants)."""

    def __init__(self, process: ProcessModel, config: FilterConfig, lumped: bool) -> None:
        """``lumped``: the process model's chain is coarser than the rig's."""
        self.process = process
        self.config = config
        self.n = process.n
        self.ib = process.bit_index
        n_dyn = process.lin.twist_index
        self._speed_rows = np.arange(n_dyn)
        # shape of the white bit-torque noise after the step (``_q``)
        nx = process.n_x
        g_tob = process.stepper.disc.g_tob
        self._gg = np.zeros((self.n, self.n))
        self._gg[:nx, :nx] = np.outer(g_tob, g_tob)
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
        self._noise_memo: _LastCall[np.ndarray] = _LastCall()
        self._q_memo: _LastCall[tuple[np.ndarray, np.ndarray]] = _LastCall()

    def grid_t(self, k: int) -> float:
        return k * self.config.dt_s

    # ----------------------------------------------------------------- start

    def start(
        self, s: Sample, u: float, wob_n: float, wob_from_surface: bool, w_ref_rad_s: float
    ) -> EkfState:
        """The state at the first surface sample ``s`` (``u`` its input, ``w_ref_rad_s`` a
        floor of the reference speed)."""
        xa, aux = self._initial(s, u, wob_n)
        t_ref = self._static_torque(aux, wob_n)
        w_ref = max(self.top_speed(s), abs(u) if self.process.top_mode != TORQUE else 0.0, 1.0)
        w_ref = max(w_ref, w_ref_rad_s)
        p = self._p0(t_ref, w_ref)
        return EkfState(
            k=0,
            xa=xa,
            p=p,
            aux=aux,
            x_prior=xa,
            p_prior=p,
            f=np.eye(self.n),
            tob_nm=0.0,
            tob_grad=np.zeros(self.n),
            tob_p=p,
            u=u,
            wob_n=wob_n,
            wob_from_surface=wob_from_surface,
            t_ref_nm=t_ref,
            w_ref_rad_s=w_ref,
            acc={},
            bit_spread=0.0,
            surface_at_k=(),
        )

    def restart(self, e: EkfState, s: Sample, k: int | None = None) -> EkfState:
        """Start over at ``s`` with the last input and WOB (a re-initialization on a
        downhole sample keeps the last surface input): on the same grid step, or on step
        ``k`` after a gap (with the sample's input, the step before is no longer held)."""
        if k is None:
            fresh = self.start(s, e.u, e.wob_n, e.wob_from_surface, e.w_ref_rad_s)
            return evolve(
                fresh, k=e.k, tob_nm=e.tob_nm, bit_spread=e.bit_spread, surface_at_k=e.surface_at_k
            )
        u = s.u if s.u is not None else e.u
        return evolve(self.start(s, u, e.wob_n, e.wob_from_surface, e.w_ref_rad_s), k=k)

    def top_speed(self, s: Sample) -> float:
        """The top speed a surface sample gives (its input or its measured speed)."""
        if s.u is not None and self.process.top_mode != TORQUE:
            return abs(s.u)
        return abs(s.values.get("top_speed", 0.0))

    def _initial(self, s: Sample, u: float, wob_n: float) -> tuple[np.ndarray, StringState]:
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

    def _static_torque(self, aux: StringState, wob_n: float) -> float:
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

    # ----------------------------------------------------------------- predict

    def _q(self, e: EkfState) -> tuple[np.ndarray, np.ndarray]:
        """Process noise entering before the step (diagonal: node speeds, scale, offset;
        a held bit absorbs it) and after it (white bit torque: what the law gets wrong,
        also whether the bit is held at all, so a measured bit speed can break a wrong
        stick). Neither array is to be changed in place (they are reused)."""
        return self._q_memo(None, (e.w_ref_rad_s, e.t_ref_nm), self._q_of)

    def _q_of(self, w_ref_rad_s: float, t_ref_nm: float) -> tuple[np.ndarray, np.ndarray]:
        c, dt, proc = self.config, self.config.dt_s, self.process
        before = np.zeros(self.n)
        before[self._speed_rows] = (c.q_speed * w_ref_rad_s) ** 2 * dt
        before[proc.i_scale] = c.q_scale**2 * dt
        before[proc.i_offset] = (c.q_offset * t_ref_nm) ** 2 * dt
        after = self._gg * (c.q_bit_torque * t_ref_nm) ** 2 / dt
        return np.diag(before), after

    def predict_to(
        self, e: EkfState, k_target: int, u_target: float
    ) -> tuple[EkfState, list[EkfState]]:
        """Grid steps up to ``k_target``; the input ramps linearly to ``u_target``. Also
        the state at each grid step left behind (for its GridStep)."""
        passed: list[EkfState] = []
        n_steps = k_target - e.k
        if n_steps <= 0:
            # a sample on the current step (after another stream's there): its input holds
            return evolve(e, u=u_target), passed
        q_before, q_after = self._q(e)
        acc = dict(e.acc)
        u_prev = e.u
        for i in range(n_steps):
            passed.append(e)
            u0 = u_prev + (u_target - u_prev) * i / n_steps
            u1 = u_prev + (u_target - u_prev) * (i + 1) / n_steps
            xa, aux, f, tob, grad = self.process.propagate(
                e.xa, e.aux, self.grid_t(e.k), u0, u1, e.wob_n
            )
            p_old = e.p
            p_in = p_old + q_before
            # F's bit row is zero in stick: the hold torque takes up the noise before it
            _, p = predict(e.xa, p_in, f, q_after)
            acc = _accumulate(acc, self.process, xa, u1)
            e = evolve(
                e,
                k=e.k + 1,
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
        return evolve(e, u=u_target, acc=acc), passed

    # ----------------------------------------------------------------- update

    def update(self, e: EkfState, s: Sample) -> tuple[EkfState, float, int]:
        """Kalman update with the sample's channels (linear); returns its NIS and dof."""
        proc = self.process
        names = tuple(s.values)  # ``sample`` keeps the channels the model has
        found = e.acc.get(s.stream)
        acc = dict(e.acc)
        acc.pop(s.stream, None)
        if s.stream == SURFACE and found is not None:
            count, mean, sq = found
            i_bit = proc.index["bit_speed"]
            m1, m2 = float(mean[i_bit]), float(sq[i_bit])
            spread = max(m2 / count - (m1 / count) ** 2, 0.0)
            e = evolve(e, bit_spread=spread)
        if not names:
            return evolve(e, acc=acc), 0.0, 0
        measured = self._measured(s.stream, names)
        rows, h, hu = measured[:3]
        z = np.array([s.values[c] for c in names])
        xa, p = e.xa, e.p
        r_diag = self._noise_memo(
            (s.stream, names),
            (e.w_ref_rad_s, e.t_ref_nm),
            lambda w_ref, t_ref: _channel_var(measured, w_ref, t_ref),
        )
        if found is not None:
            # box-averaged channels: innovation against the mean along the trajectory since
            # the stream's last sample, and its spread added to the noise
            count, mean, sq = found
            pred = mean[rows] / count
            var = sq[rows] / count - pred**2
            r_diag = r_diag + np.maximum(var, 0.0)
        else:
            pred = h @ xa + hu * e.u
        y = z - pred
        ph = p @ h.T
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
            x_new = xa + k @ y
            # Joseph form (I - K H) P (I - K H)^T + K R K^T, each factor I - K H applied
            # as a rank-m update (H P = (P H^T)^T, P symmetric), the last two terms
            # joined: A - (A H^T - K R) K^T with A = (I - K H) P, R diagonal; 4 m n^2
            # operations instead of the 2 n^3 of two full products
            ikh_p = p - k @ ph.T
            p_new = ikh_p - (ikh_p @ h.T - k * r_diag) @ k.T
        x_new, aux = self._stick_projection(x_new, e.aux)
        return evolve(e, xa=x_new, p=p_new, aux=aux, acc=acc), nis, len(names)

    def _stick_projection(self, xa: np.ndarray, aux: StringState) -> tuple[np.ndarray, StringState]:
        """An update that takes the bit speed to or below zero puts it in stick (the bit
        drills forward; the Stepper decides at the next step whether it breaks away)."""
        w = float(xa[self.ib])
        stuck = w <= 0.0
        if stuck:
            xa = xa.copy()
            xa[self.ib] = 0.0
            w = 0.0
        a = aux
        return xa, StringState(a.x, w, a.alpha_rad_s2, a.phi_bit_rad, stuck, a.z_law, a.z_eff)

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


class _LastCall(Generic[T]):
    """Memo of a function of a few floats, per key: the value for the arguments of the
    key's last call (a filter's reference speed and torque settle early in a run)."""

    def __init__(self) -> None:
        self._last: dict[Hashable, tuple[tuple[float, ...], T]] = {}

    def __call__(self, key: Hashable, args: tuple[float, ...], compute: Callable[..., T]) -> T:
        hit = self._last.get(key)
        if hit is None or hit[0] != args:
            hit = (args, compute(*args))
            self._last[key] = hit
        return hit[1]


def _channel_var(
    measured: tuple[np.ndarray, ...], w_ref_rad_s: float, t_ref_nm: float
) -> np.ndarray:
    """Noise variance of each channel of an ``Ekf._measured`` set: the sensor's plus the
    modelling error, a fraction of the reference speed (speed channels) or torque (torque
    channels)."""
    *_, sensor_var, of_speed, of_torque = measured
    return sensor_var + (of_speed * w_ref_rad_s + of_torque * t_ref_nm) ** 2


def _accumulate(acc: Accumulated, proc: ProcessModel, xa: np.ndarray, u: float) -> Accumulated:
    """Add the predicted channels at one grid step to every stream's running mean."""
    values = proc.h_all @ xa + proc.hu_all * u
    squares = values**2
    out = {}
    for stream in MEASURED:
        found = acc.get(stream)
        if found is None:
            out[stream] = (1, values.copy(), squares.copy())
        else:
            count, s1, s2 = found
            out[stream] = (count + 1, s1 + values, s2 + squares)
    return out
