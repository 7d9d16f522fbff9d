"""Fixed-lag Rauch-Tung-Striebel smoother over the filter's grid steps.

The filter hands over one ``GridStep`` per grid step (prior, Jacobian into it,
posterior). Once ``lag + block`` records are buffered, one backward pass

    G_k = P_k|k F_{k+1}^T P_{k+1|k}^-1
    x_k|N = x_k|k + G_k (x_{k+1|N} - x_{k+1|k})
    P_k|N = P_k|k + G_k (P_{k+1|N} - P_{k+1|k}) G_k^T

smooths the oldest ``block`` records, each with at least ``lag`` steps of later data,
and emits the estimates at their surface samples. The gain G_k is computed once, when
record k+1 arrives, so a pass is matrix products only; batching ``block`` records per
pass keeps it at (lag + block) / block backward steps per grid step. A pass is not run
at once but spread over the next ``block`` grid steps, a few backward steps each, and its
estimates go out in time order over the next half block, a few each step, so no single
sample carries a pass or its block of estimates (a live service's per-sample time stays
flat). The estimates come out between ``lag`` and ``lag + 2.5 block`` steps late. A state
known exactly in the
prior (a held bit's speed when no bit-torque noise is set) is left out of the gain
(pseudo-inverse).

The torque on bit of step k is the filter's TOB of that step corrected to first order
with the smoothed state it was computed from (record k-1).

The recursion is exact for a linear system; over a breakaway on a steep velocity-weakening
law the Jacobian is far from the step the mean took, and products of such gains can run
away (on the lab rig, to 1e16 rpm). A smoothed state must lie within the filtered one's
spread: a backward step that moves a state more than ``MAX_CORRECTION_STD`` filtered
standard deviations, or leaves a variance negative or above the filtered one, is where the
linearization broke, and the pass starts again there from the filtered state (counted,
``resets``).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from scipy.linalg.lapack import dposv

from replay.units import RAD_S_PER_RPM
from twin.estimate.output import GridStep, bit_variance

MAX_CORRECTION_STD = 6.0
# rounding of variances that should be equal (a state the later data do not inform)
VARIANCE_ROUNDING = 1e-9


class SmoothedEstimate(NamedTuple):
    t_ns: int
    bit_rpm: float
    bit_rpm_std: float
    tob_nm: float
    tob_nm_std: float
    mode: str


class Smoother(Protocol):
    """What the estimator asks of its smoother (``FixedLagSmoother``, or one served by
    another process)."""

    lag: int  # grid steps
    resets: int  # backward steps started again from the filtered state (module doc)

    def push(self, records: Iterable[GridStep]) -> list[SmoothedEstimate]: ...

    def flush(self) -> list[SmoothedEstimate]: ...


class FixedLagSmoother:
    """Buffer of step records; ``push`` returns the estimates that became final."""

    def __init__(self, lag_steps: int, bit_index: int, block_steps: int | None = None) -> None:
        self.lag = max(1, int(lag_steps))
        self.block = max(1, block_steps if block_steps is not None else self.lag // 2)
        self.ib = bit_index
        self._buf: deque[GridStep] = deque()
        # G_k of every buffered record but the newest, computed once as its successor
        # arrives: the backward pass is then matrix products only
        self._gains: deque[np.ndarray] = deque()
        self._before: tuple[np.ndarray, np.ndarray, GridStep] | None = None
        self._pass: _Pass | None = None
        self._out: _Emission | None = None  # a finished pass whose estimates go out
        self.resets = 0

    def push(self, records: Iterable[GridStep]) -> list[SmoothedEstimate]:
        out: list[SmoothedEstimate] = []
        for r in records:
            if self._buf and r.k != self._buf[-1].k + 1:
                out += self.flush()  # a gap (re-initialization): start over
                self._before = None
            if self._buf:
                self._gains.append(_gain(self._buf[-1], r))
            self._buf.append(r)
            if self._out is not None:
                out += self._emit(self._out.per_step)
            if self._pass is None and len(self._buf) >= self.lag + self.block:
                self._pass = _Pass(list(self._buf), list(self._gains), self.block)
            if self._pass is not None and self._pass.advance(self._pass.steps_per_push):
                self._finish_pass(max(1, self.block // 2))
        return out

    def flush(self) -> list[SmoothedEstimate]:
        """Smooth and emit everything buffered (end of the data)."""
        out = self._emit(None)
        if self._pass is not None:
            self._pass.advance(None)
            self._finish_pass(1)
            out += self._emit(None)
        if self._buf:
            self._pass = _Pass(list(self._buf), list(self._gains), len(self._buf))
            self._pass.advance(None)
            self._finish_pass(1)
            out += self._emit(None)
        return out

    def _finish_pass(self, spread_steps: int) -> None:
        """The pass's records leave the buffer; their estimates go out over the next
        ``spread_steps`` grid steps (all of them before the next pass can finish)."""
        pas = self._pass
        assert pas is not None and pas.done and self._out is None
        self._pass = None
        self.resets += pas.resets
        self._out = _Emission(pas, self._before, math.ceil(pas.count / spread_steps))
        last = pas.count - 1
        self._before = (pas.xs[last], pas.ps[last], pas.recs[last])
        for _ in range(pas.count):
            self._buf.popleft()
            if self._gains:
                self._gains.popleft()

    def _emit(self, steps: int | None) -> list[SmoothedEstimate]:
        """The estimates of the next ``steps`` records of the finished pass (all: None)."""
        em = self._out
        if em is None:
            return []
        pas, out = em.pas, []
        stop = pas.count if steps is None else min(em.j + steps, pas.count)
        for j in range(em.j, stop):
            r = pas.recs[j]
            if r.surface_t_ns:
                prev = (pas.xs[j - 1], pas.ps[j - 1], pas.recs[j - 1]) if j > 0 else em.before
                tob, tob_var = r.tob_nm, 0.0
                if prev is not None:
                    x_s, p_s, rec_prev = prev
                    tob = r.tob_nm + float(r.tob_grad @ (x_s - rec_prev.x_post))
                    tob_var = float(r.tob_grad @ p_s @ r.tob_grad)
                w = float(pas.xs[j][self.ib]) / RAD_S_PER_RPM
                w_var = bit_variance(float(pas.ps[j][self.ib, self.ib]), r.bit_var_unresolved)
                w_std = math.sqrt(w_var) / RAD_S_PER_RPM
                for t_ns in r.surface_t_ns:
                    out.append(
                        SmoothedEstimate(t_ns, w, w_std, tob, math.sqrt(max(tob_var, 0.0)), r.mode)
                    )
        em.j = stop
        if stop == pas.count:
            self._out = None
        return out


@dataclass
class _Emission:
    """A finished pass handing out its estimates, ``per_step`` records per grid step."""

    pas: _Pass
    before: tuple[np.ndarray, np.ndarray, GridStep] | None
    per_step: int
    j: int = 0  # next record to emit


class _Pass:
    """One backward pass over a snapshot of the buffer, run a few steps at a time; the
    smoothed states of its oldest ``count`` records are final once it is ``done``."""

    def __init__(self, recs: list[GridStep], gains: list[np.ndarray], count: int) -> None:
        n = len(recs)
        self.recs, self.gains, self.count = recs, gains, count
        self.xs: list[np.ndarray] = [np.empty(0)] * n
        self.ps: list[np.ndarray] = [np.empty(0)] * n
        self.xs[-1], self.ps[-1] = recs[-1].x_post, recs[-1].p_post
        self.j = n - 2
        self.resets = 0
        # done within ``count`` pushes: the next pass can start as this one ends
        self.steps_per_push = math.ceil(n / count)

    @property
    def done(self) -> bool:
        return self.j < 0

    def advance(self, steps: int | None) -> bool:
        """Run up to ``steps`` backward steps (all with None); True once done."""
        stop = -1 if steps is None else max(self.j - steps, -1)
        xs, ps, recs, gains = self.xs, self.ps, self.recs, self.gains
        for j in range(self.j, stop, -1):
            r, nxt, g = recs[j], recs[j + 1], gains[j]
            dx = g @ (xs[j + 1] - nxt.x_prior)
            p = r.p_post + g @ (ps[j + 1] - nxt.p_prior) @ g.T
            if _within(dx, p, r.p_post):
                xs[j], ps[j] = r.x_post + dx, p
            else:
                xs[j], ps[j] = r.x_post, r.p_post
                self.resets += 1
        self.j = stop
        return self.done


def _within(dx: np.ndarray, p: np.ndarray, p_filtered: np.ndarray) -> bool:
    """Whether a smoothed correction ``dx`` and covariance ``p`` are consistent with the
    filtered covariance (module doc)."""
    var_f = p_filtered.diagonal()
    var = p.diagonal()
    slack = VARIANCE_ROUNDING * (var_f + VARIANCE_ROUNDING)
    return bool(
        np.all(dx * dx <= MAX_CORRECTION_STD**2 * var_f + slack)
        and np.all(var >= -slack)
        and np.all(var <= var_f + slack)
    )


def _gain(r: GridStep, nxt: GridStep) -> np.ndarray:
    """G_k = P_k|k F_{k+1}^T P_{k+1|k}^+ . States known exactly in the prior (zero
    variance) carry no correction: the pseudo-inverse leaves them out."""
    fp = nxt.f @ r.p_post
    known = nxt.p_prior.diagonal() <= 0.0
    if not known.any():
        # P_k+1|k is symmetric positive definite: Cholesky, LAPACK directly (the wrappers
        # cost more than the solve at this size)
        _, sol, info = dposv(nxt.p_prior, fp)
        return sol.T if info == 0 else np.zeros_like(r.p_post)
    idx = np.flatnonzero(~known)
    g = np.zeros_like(r.p_post)
    _, sol, info = dposv(nxt.p_prior[np.ix_(idx, idx)], fp[idx])
    if info == 0:
        g[:, idx] = sol.T
    return g
