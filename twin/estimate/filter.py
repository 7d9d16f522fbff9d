"""The twin's filter: asynchronous surface and downhole samples (``twin.estimate.intake``)
through a small reorder window (``twin.estimate.reorder``) into an extended Kalman filter
on the lumped string (``twin.estimate.ekf``), checked after every update
(``twin.estimate.consistency``), with bit estimates and grid-step records as output
(``twin.estimate.output``).

The step is pure: ``step(state, message) -> (state, outputs)``; the state is ``Waiting``
until the first surface sample with a WOB starts the filter, ``Running`` after. A sample
older than the filter's time is stale and dropped (counted). The filter runs on a fixed
grid of ``dt_s``: a sample is applied at the nearest grid time not before the filter's
time.

Gaps (``twin.gaps``): a surface sample more than ``gap_s`` (a few stick-slip periods of the
model's string) after the filter's time, or before it (the source's clock stepped back), is
a restart, never a walk through the pause: the filter starts over at that sample on its
grid step, as on a re-initialization, and hands over the step before the gap so the
smoother's chain ends there. A downhole sample that far ahead waits for the surface clock
and is dropped (``ahead_downhole``), one that far behind is stale. Each restart is one
``Gap`` in ``Outputs.gaps``. The cost is therefore bounded by the data, not the time span.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from replay.codec import Message
from replay.units import RAD_S_PER_RPM
from twin.estimate import consistency
from twin.estimate.config import FilterConfig
from twin.estimate.consistency import NO_WINDOW, NisWindow
from twin.estimate.ekf import Ekf, EkfState
from twin.estimate.intake import DOWNHOLE, SURFACE, Sample, sample
from twin.estimate.output import (
    FUSED,
    RESOLVE_FRACTION_OF_TRAVEL,
    SURFACE_ONLY,
    BitEstimate,
    GridStep,
    Innovation,
    Outputs,
    bit_variance,
)
from twin.estimate.process import ProcessModel
from twin.estimate.reorder import ReorderWindow
from twin.frozen import evolve
from twin.gaps import Gap, string_gap_bound_s


@dataclass(frozen=True)
class Waiting:
    """The filter before it starts: the first surface message's stamp once it came (the
    clock's origin), the reorder window and the last WOB a sample carried."""

    t0_ns: int | None = None
    window: ReorderWindow = field(default_factory=ReorderWindow)
    wob_n: float | None = None
    wob_from_surface: bool = False

    @property
    def surface_interval_s(self) -> None:
        """No surface sample applied yet."""
        return None


@dataclass(frozen=True)
class Running:
    """The filter once started."""

    t0_ns: int
    window: ReorderWindow
    ekf: EkfState
    nis: Mapping[str, NisWindow]  # per stream, since the last (re)start
    last_downhole_s: float  # -inf before the first downhole update
    last_surface_s: float  # -inf before the first surface sample applied
    surface_interval_s: float | None  # mean interval, from the second surface sample on
    reinits: int = 0


FilterState = Waiting | Running


class Filter:
    """The filter of one model on one rig: settings and process model, no mutable state
    (beside a cache of constants derived from them)."""

    def __init__(self, process: ProcessModel, config: FilterConfig, lumped: bool = False) -> None:
        """``lumped``: the process model's chain is coarser than the rig's."""
        self.process = process
        self.config = config
        self.kf = Ekf(process, config, lumped)
        self.n = process.n
        self.ib = process.bit_index
        self.travel_s = process.travel_time_s()
        # a first-mode period is four travel times (``ProcessModel.travel_time_s``)
        self.gap_s = string_gap_bound_s(0.25 / self.travel_s)

    def initial_state(self) -> FilterState:
        return Waiting()

    def step(self, state: FilterState, msg: Message) -> tuple[FilterState, Outputs]:
        """Take one message: buffer it and process whatever the reorder window releases."""
        t0_ns = state.t0_ns
        if t0_ns is None:
            if msg.topic != SURFACE:
                return state, Outputs(events=(f"before_surface_{msg.topic}",))
            t0_ns = msg.t_ns
            state = replace(state, t0_ns=t0_ns)
        s = sample(msg, t0_ns, self.config, self.process)
        if s is None:
            return state, Outputs()
        before = Outputs()
        if isinstance(state, Running) and s.t_s < self._stale_before(state):
            if s.stream != SURFACE or not self._is_gap(state, s):
                window = state.window.seen(s)
                return evolve(state, window=window), Outputs(events=(f"stale_{s.stream}",))
            # the clock stepped back: what is held goes first, the newer times are forgotten
            state, before = self._release(state, flush=True)
            state = evolve(state, window=ReorderWindow())
        state = evolve(state, window=state.window.seen(s).hold(s))
        state, out = self._release(state, flush=False)
        return state, _joined(before, out)

    def flush(self, state: FilterState) -> tuple[FilterState, Outputs]:
        """Process everything still in the reorder window and hand over the current grid
        step's record too (end of the data)."""
        state, out = self._release(state, flush=True)
        if not isinstance(state, Running):
            return state, out
        return state, replace(out, records=(*out.records, self._record(state, state.ekf)))

    def _release(self, state: FilterState, flush: bool) -> tuple[FilterState, Outputs]:
        estimates: list[BitEstimate] = []
        records: list[GridStep] = []
        events: list[str] = []
        gaps: list[Gap] = []
        while (released := state.window.release(self.config.reorder_window_s, flush)) is not None:
            window, head = released
            state = evolve(state, window=window)
            if isinstance(state, Running) and self._is_gap(state, head):
                if head.stream != SURFACE:
                    events.append(f"ahead_{head.stream}")  # waits for the surface clock
                    continue
                state, gap, rec = self._after_gap(state, head)
                records.append(rec)
                gaps.append(gap)
            state, est, recs, ev = self._apply(state, head)
            records += recs
            events += ev
            if est is not None:
                restarted = bool(gaps) and gaps[-1].to_ns == head.t_ns
                estimates.append(replace(est, reinitialized=True) if restarted else est)
        return state, Outputs(tuple(estimates), tuple(records), tuple(events), tuple(gaps))

    def _is_gap(self, state: Running, s: Sample) -> bool:
        """Whether ``s`` lies more than a gap away from the filter's time, either way."""
        return abs(s.t_s - self.kf.grid_t(state.ekf.k)) > self.gap_s

    def _after_gap(self, state: Running, s: Sample) -> tuple[Running, Gap, GridStep]:
        """The filter started over at surface sample ``s`` on its grid step, the gap, and
        the record of the step before it (the smoother's chain ends there)."""
        e = state.ekf
        gap = Gap(state.t0_ns + round(self.kf.grid_t(e.k) * 1e9), s.t_ns)
        fresh = self.kf.restart(e, s, k=round(s.t_s / self.config.dt_s))
        after = evolve(
            state,
            ekf=fresh,
            nis={},
            last_downhole_s=-math.inf,
            last_surface_s=-math.inf,  # the pause is no surface interval
        )
        return after, gap, self._record(state, e)

    def _stale_before(self, state: Running) -> float:
        """Samples before this time (s) come too late for the filter."""
        return self.kf.grid_t(state.ekf.k) - 0.5 * self.config.dt_s

    def _start(self, state: Waiting, s: Sample, wob_n: float) -> Running:
        # t0 is set with the first surface message, before any sample is held
        assert state.t0_ns is not None
        u = s.u if s.u is not None else 0.0
        return Running(
            t0_ns=state.t0_ns,
            window=state.window,
            ekf=self.kf.start(s, u, wob_n, state.wob_from_surface, 1.0),
            nis={},
            last_downhole_s=-math.inf,
            last_surface_s=-math.inf,
            surface_interval_s=None,
        )

    def _apply(
        self, state: FilterState, s: Sample
    ) -> tuple[FilterState, BitEstimate | None, list[GridStep], list[str]]:
        """Predict to a released sample and update with it."""
        events: list[str] = []
        if isinstance(state, Waiting):
            if s.wob_n is not None:
                state = replace(state, wob_n=s.wob_n, wob_from_surface=s.stream == SURFACE)
            if s.stream != SURFACE:
                return state, None, [], [f"before_surface_{s.stream}"]
            wob = state.wob_n if state.wob_n is not None else self.config.wob_default_n
            if wob is None:
                return state, None, [], ["no_wob"]
            state = self._start(state, s, wob)
        if s.t_s < self._stale_before(state):
            return state, None, [], [f"stale_{s.stream}"]
        e = state.ekf
        k_target = max(e.k, round(s.t_s / self.config.dt_s))
        u_target = s.u if s.u is not None else e.u
        if s.wob_n is not None and (s.stream == SURFACE or not e.wob_from_surface):
            e = evolve(e, wob_n=s.wob_n, wob_from_surface=s.stream == SURFACE)
        e, passed = self.kf.predict_to(e, k_target, u_target)
        records = [self._record(state, p) for p in passed]
        e, nis, dof = self.kf.update(e, s)
        windows = state.nis
        if dof > 0:
            windows = {
                **windows,
                s.stream: windows.get(s.stream, NO_WINDOW).add(nis, dof, self.config.nis_window),
            }
        state = evolve(state, ekf=e, nis=windows)
        if s.stream == DOWNHOLE and dof > 0:
            state = evolve(state, last_downhole_s=s.t_s)
        if s.stream == SURFACE:
            interval = state.surface_interval_s
            if state.last_surface_s > -math.inf:
                d = s.t_s - state.last_surface_s
                interval = d if interval is None else 0.9 * interval + 0.1 * d
            e = evolve(
                e,
                # the run's reference speed: the surface speed once it is reached
                w_ref_rad_s=max(e.w_ref_rad_s, self.kf.top_speed(s)),
                surface_at_k=(*e.surface_at_k, s.t_ns),
            )
            state = evolve(state, ekf=e, last_surface_s=s.t_s, surface_interval_s=interval)
        problem = consistency.problem(e.xa, e.p, state.nis, s.stream, self.config)
        if problem:
            events.append(f"reinit: {problem}")
            state = evolve(state, ekf=self.kf.restart(e, s), nis={}, reinits=state.reinits + 1)
        est = self._estimate(state, s, bool(problem)) if s.stream == SURFACE else None
        return state, est, records, events

    # ----------------------------------------------------------------- output

    def _mode(self, state: Running, t_s: float) -> str:
        fused = t_s - state.last_downhole_s <= self.config.fused_timeout_s
        return FUSED if fused else SURFACE_ONLY

    def _record(self, state: Running, e: EkfState) -> GridStep:
        """The record of grid step ``e.k`` (``state``: the filter around it)."""
        return GridStep(
            k=e.k,
            x_prior=e.x_prior,
            p_prior=e.p_prior,
            f=e.f,
            x_post=e.xa,
            p_post=e.p,
            tob_nm=e.tob_nm,
            tob_grad=e.tob_grad,
            mode=self._mode(state, self.kf.grid_t(e.k)),
            surface_t_ns=e.surface_at_k,
            bit_var_unresolved=0.0 if self.resolves(state) else e.bit_spread,
        )

    def _estimate(self, state: Running, s: Sample, reinit: bool) -> BitEstimate:
        e = state.ekf
        ib = self.ib
        tob_var = float(e.tob_grad @ e.tob_p @ e.tob_grad)
        windows = {
            name: Innovation(float(w.values[-1]), w.dof, w.mean, len(w.values))
            for name, w in state.nis.items()
            if len(w.values)
        }
        own = windows.get(SURFACE, Innovation(0.0, 0, 0.0, 0))
        resolved = self.resolves(state)
        var = bit_variance(float(e.p[ib, ib]), 0.0 if resolved else e.bit_spread)
        return BitEstimate(
            t_ns=s.t_ns,
            bit_rpm=float(e.xa[ib]) / RAD_S_PER_RPM,
            bit_rpm_std=math.sqrt(var) / RAD_S_PER_RPM,
            tob_nm=e.tob_nm,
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


def _joined(a: Outputs, b: Outputs) -> Outputs:
    return Outputs(
        a.estimates + b.estimates, a.records + b.records, a.events + b.events, a.gaps + b.gaps
    )
