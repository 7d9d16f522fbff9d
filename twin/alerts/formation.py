"""Formation change: sequential change-point detection on the normalized drilling response.

Quantities, each averaged over the averaging span ``avg_s``, or while the bit stick-slips
over each complete cycle (one stick onset to the next, ``twin.analysis.stick_slip``) and
there over the samples where the bit slips (speed above ``slip_rel`` SRPM): while the bit is
stuck its torque is the string's wind-up, not the rock's response, while in slip it is the
kinetic bit-rock torque, so a change of the rock shows in the first slip phase after it
instead of in the cycle-averaged torque, which follows only as the cycle adapts (seed 000,
Eq. 5/7). A span of time would cut cycles at random places and carry their variation into
the baseline's spread; whole cycles repeat closely. The kinetic torque depends on the slip
speed, so a cycle whose mean slip speed is more than ``slip_moved_rel`` off the baseline's
(an atypical cycle) is not compared:

* effective bit friction mu = TOB / (WOB R_bit) (TOB from the twin's estimate when present);
* mechanical specific energy MSE = WOB / A + 2 pi N TOB / (A ROP), A = pi R_bit^2, N the
  rotary speed (SRPM) in rev/s (Teale's MSE, seed 004_54ebcbd05eef0e09), where ROP is
  measured;
* depth of cut per revolution d = ROP / N, and the velocity dependence d mu / d(bit RPM)
  (least squares over the span while the bit speed varies), reported as evidence.

Detector (two-sided CUSUM, Page 1954): with r = x / x0 - 1 against the baseline mean x0,
g+ = max(0, g+ + (r - k) dt) and g- = max(0, g- - (r + k) dt), k = drift_rel + noise_sigmas
* std(r) over the baseline; an alarm when g+ or g- reaches threshold_rel_s, on mu or MSE.
The change time is the last time the alarming sum was zero. The baseline is learnt for
``baseline_s`` after ``settle_s``, and again after every set-point change, every change of
the stick-slip alert state (raised or not) and every alarm, and when the span's mean WOB
moves off the baseline's by more than ``wob_moved_rel`` (a WOB step under way before it is
recognized as one): neither a WOB/RPM step nor a stick-slip onset is taken for a formation
change. In stick-slip the settle and learn phases count complete cycles
(``settle_cycles``, ``baseline_cycles``) and the CUSUM advances by one cycle at a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from replay.units import RAD_S_PER_RPM
from twin.alerts.rolling import Rolling
from twin.analysis.stick_slip import stick_phases
from twin.frozen import evolve

NAMES = ("mu", "mse_pa", "doc_m", "mu_slope_per_rpm", "tob_nm", "wob_n", "bit_rpm")
DETECTED = (0, 1)  # indices of NAMES the CUSUM watches
WOB, RPM = NAMES.index("wob_n"), NAMES.index("bit_rpm")
NO_RADIUS_NAME = "tob_per_wob_m"  # what mu is called when the bit radius is unknown


@dataclass(frozen=True)
class FormationSettings:
    avg_s: float = 2.0
    settle_s: float = 5.0
    baseline_s: float = 10.0
    settle_cycles: int = 1  # in stick-slip: complete cycles to wait after a regime change
    baseline_cycles: int = 3  # in stick-slip: complete cycles the baseline is learnt from
    buffer_cycles: float = 3.0  # in stick-slip: cycles of samples kept to find the last one
    buffer_min_s: float = 60.0
    slip_rel: float = 0.5  # in stick-slip: the bit slips above this fraction of SRPM
    wob_moved_rel: float = 0.05  # the span's WOB this far off the baseline: a set-point move
    slip_moved_rel: float = 0.2  # in stick-slip: a slip speed this far off is another cycle
    drift_rel: float = 0.05
    noise_sigmas: float = 3.0
    threshold_rel_s: float = 0.3
    changed_rel: float = 0.1  # a quantity is listed as changed beyond this
    min_coverage: float = 0.5  # fraction of the span the samples must cover
    slope_min_spread_rel: float = 0.1  # bit speed spread (of SRPM) needed for a slope


@dataclass(frozen=True)
class Cusum:
    mean: float
    k: float
    g_pos: float = 0.0
    g_neg: float = 0.0
    t0_pos_s: float = 0.0
    t0_neg_s: float = 0.0
    sum_pos: float = 0.0
    n_pos: int = 0
    sum_neg: float = 0.0
    n_neg: int = 0

    def update(self, t_s: float, dt_s: float, x: float) -> Cusum:
        r = x / self.mean - 1.0
        gp = max(0.0, self.g_pos + (r - self.k) * dt_s)
        gn = max(0.0, self.g_neg - (r + self.k) * dt_s)
        return evolve(
            self,
            g_pos=gp,
            g_neg=gn,
            t0_pos_s=self.t0_pos_s if gp > 0 else t_s,
            t0_neg_s=self.t0_neg_s if gn > 0 else t_s,
            sum_pos=self.sum_pos + r if gp > 0 else 0.0,
            n_pos=self.n_pos + 1 if gp > 0 else 0,
            sum_neg=self.sum_neg + r if gn > 0 else 0.0,
            n_neg=self.n_neg + 1 if gn > 0 else 0,
        )


@dataclass(frozen=True)
class Baseline:
    mean: tuple[float, ...]
    std: tuple[float, ...]


@dataclass(frozen=True)
class FormationEvent:
    """An alarm (``raised``) or the end of learning the new formation (``cleared``)."""

    state: str
    t_s: float
    t_change_s: float
    confidence: float
    depth_m: float | None
    quantities: dict[str, dict[str, float]]
    changed: tuple[str, ...]
    mu_name: str


@dataclass(frozen=True)
class Drilling:
    """What the detector reads of the operating point at an evaluation: SRPM, the speed
    below which the bit sticks, the bit radius, ROP and depth (None when unknown)."""

    srpm_rad_s: float
    stick_rad_s: float
    radius_m: float | None
    rop_m_s: float | None
    depth_m: float | None

    @property
    def mu_name(self) -> str:
        return "mu" if self.radius_m else NO_RADIUS_NAME


@dataclass(frozen=True)
class FormationState:
    samples: Rolling = field(default_factory=lambda: Rolling(3))  # TOB, WOB, omega
    regime: tuple[int, float] | None = None
    phase: str = "settle"  # settle -> learn -> watch
    phase_until_s: float = -math.inf
    learnt: tuple[tuple[float, ...], ...] = ()
    baseline: Baseline | None = None
    cusums: tuple[Cusum | None, ...] = ()
    t_prev_s: float | None = None
    alarmed: bool = False  # an alarm waits for the new baseline (then cleared)
    cycle_end_s: float = -math.inf  # in stick-slip: end of the last cycle evaluated
    phase_cycles: int = 0  # in stick-slip: cycles seen in the current phase


def push(
    st: FormationState, t_s: float, tob_nm: float, wob_n: float, omega: float
) -> FormationState:
    return evolve(st, samples=st.samples.push(t_s, tob_nm, wob_n, omega))


def _values(rows: np.ndarray, d: Drilling, s: FormationSettings) -> tuple[float, ...] | None:
    radius_m, rop_m_s, srpm_rad_s = d.radius_m, d.rop_m_s, d.srpm_rad_s
    tob, wob, omega = rows[:, 1], rows[:, 2], rows[:, 3]
    tob_m, wob_m, om_m = float(tob.mean()), float(wob.mean()), float(omega.mean())
    if wob_m <= 0:
        return None
    r = radius_m or 1.0
    mu = tob_m / (wob_m * r)
    mse = doc = slope = math.nan
    if radius_m and rop_m_s and rop_m_s > 0:
        area = math.pi * radius_m**2
        mse = wob_m / area + tob_m * srpm_rad_s / (area * rop_m_s)
    if rop_m_s:
        doc = rop_m_s / (srpm_rad_s / (2 * math.pi))
    rpm = omega / RAD_S_PER_RPM
    if np.ptp(omega) > s.slope_min_spread_rel * srpm_rad_s and np.all(wob > 0):
        dx = rpm - rpm.mean()  # least-squares slope of the instantaneous mu on bit RPM
        slope = float(np.dot(dx, tob / (wob * r)) / np.dot(dx, dx))
    return (mu, mse, doc, slope, tob_m, wob_m, om_m / RAD_S_PER_RPM)


def _baseline(learnt: tuple[tuple[float, ...], ...]) -> Baseline:
    a = np.array(learnt, dtype=float)
    mean, std = [], []
    for col in a.T:
        ok = col[np.isfinite(col)]
        mean.append(float(ok.mean()) if ok.size else math.nan)
        std.append(float(ok.std()) if ok.size else math.nan)
    return Baseline(tuple(mean), tuple(std))


def _cusums(b: Baseline, s: FormationSettings, t_s: float) -> tuple[Cusum | None, ...]:
    out: list[Cusum | None] = []
    for i in DETECTED:
        m, sd = b.mean[i], b.std[i]
        if not (math.isfinite(m) and m != 0 and math.isfinite(sd)):
            out.append(None)
            continue
        k = s.drift_rel + s.noise_sigmas * sd / abs(m)
        out.append(Cusum(m, k, t0_pos_s=t_s, t0_neg_s=t_s))
    return tuple(out)


def _quantities(b: Baseline, x: tuple[float, ...], mu_name: str) -> dict[str, dict[str, float]]:
    q = {}
    for name, before, after in zip(NAMES, b.mean, x, strict=True):
        if not (math.isfinite(before) and math.isfinite(after)):
            continue
        entry = {"before": before, "after": after}
        if before != 0:
            entry["change_pct"] = (after / before - 1.0) * 100.0
        q[mu_name if name == "mu" else name] = entry
    return q


def evaluate(
    st: FormationState,
    t_s: float,
    regime: tuple[int, float],
    cycle_s: float,
    d: Drilling,
    s: FormationSettings,
) -> tuple[FormationState, FormationEvent | None]:
    """One evaluation at ``t_s``; ``regime`` = (1 while a stick-slip alert is raised else 0,
    time of the last set-point change); ``cycle_s`` = the stick-slip period (or window)."""
    in_ss = regime[0] > 0
    if regime != st.regime:
        st = evolve(
            st,
            regime=regime,
            phase="settle",
            phase_until_s=t_s + s.settle_s,
            learnt=(),
            phase_cycles=0,
            cycle_end_s=t_s,
        )
    if in_ss:
        return _evaluate_cycle(st, t_s, cycle_s, d, s)
    samples = st.samples.seal(t_s - s.avg_s)
    st = evolve(st, samples=samples)
    rows = samples.since(t_s - s.avg_s)
    x = None
    if rows.shape[0] >= 3 and rows[-1, 0] - rows[0, 0] >= s.min_coverage * s.avg_s:
        x = _values(rows, d, s)
    if x is None:  # no sum over the time without a value: the next one weighs only itself
        return evolve(st, t_prev_s=None), None
    if st.phase == "settle":
        if t_s >= st.phase_until_s:
            st = evolve(st, phase="learn", phase_until_s=t_s + s.baseline_s, learnt=())
        return st, None
    if st.phase == "learn":
        if t_s < st.phase_until_s:
            return evolve(st, learnt=(*st.learnt, x)), None
        return _learnt(st, (*st.learnt, x), t_s, x, d, s)
    return _watch(st, t_s, t_s, x, s.avg_s, False, d, s)


def _evaluate_cycle(
    st: FormationState,
    t_s: float,
    cycle_s: float,
    d: Drilling,
    s: FormationSettings,
) -> tuple[FormationState, FormationEvent | None]:
    """In stick-slip the quantities are those of each complete cycle, one stick onset to the
    next, over its slip samples: a time span cuts cycles at random places and so carries
    their variation, while the slip phase of a whole cycle repeats closely from one cycle
    to the next. The phases count cycles."""
    samples = st.samples.seal(t_s - max(s.buffer_min_s, s.buffer_cycles * cycle_s))
    st = evolve(st, samples=samples)
    rows = samples.since(-math.inf)
    # a cycle can only end after the last one if a stick began since, and a stick phase
    # begins at a sample below the stick speed: without one, nothing to look for
    if rows.shape[0] < 3 or not np.any(
        np.abs(rows[rows[:, 0] > st.cycle_end_s, 3]) < d.stick_rad_s
    ):
        return st, None
    onsets = stick_phases(rows[:, 0], rows[:, 3], d.stick_rad_s)
    starts = onsets.starts_s[~onsets.censored | (onsets.starts_s > rows[0, 0])]
    done = np.flatnonzero(starts[1:] > st.cycle_end_s)
    if not done.size:
        return st, None
    a, b = float(starts[done[-1]]), float(starts[done[-1] + 1])
    st = evolve(st, cycle_end_s=b)
    t = rows[:, 0]
    cycle = rows[(t >= a) & (t < b) & (rows[:, 3] > s.slip_rel * d.srpm_rad_s)]
    x = _values(cycle, d, s) if cycle.shape[0] >= 3 else None
    if x is None:
        return st, None
    if st.phase == "settle":
        seen = st.phase_cycles + 1
        if seen < s.settle_cycles:
            return evolve(st, phase_cycles=seen), None
        return evolve(st, phase="learn", learnt=(), phase_cycles=0), None
    if st.phase == "learn":
        learnt = (*st.learnt, x)
        if len(learnt) < s.baseline_cycles:
            return evolve(st, learnt=learnt), None
        return _learnt(st, learnt, b, x, d, s)
    return _watch(evolve(st, t_prev_s=a), b, t_s, x, b - a, True, d, s)


def _learnt(
    st: FormationState,
    learnt: tuple[tuple[float, ...], ...],
    t_s: float,
    x: tuple[float, ...],
    d: Drilling,
    s: FormationSettings,
) -> tuple[FormationState, FormationEvent | None]:
    """The baseline from what was learnt; the clear of a waiting alarm."""
    b = _baseline(learnt)
    st = evolve(st, phase="watch", learnt=(), baseline=b, cusums=_cusums(b, s, t_s), t_prev_s=t_s)
    if not st.alarmed:
        return st, None
    q = _quantities(b, x, d.mu_name)
    return evolve(st, alarmed=False), FormationEvent(
        "cleared", t_s, t_s, 1.0, d.depth_m, q, (), d.mu_name
    )


def _watch(
    st: FormationState,
    t_s: float,
    t_event_s: float,
    x: tuple[float, ...],
    span_s: float,
    in_ss: bool,
    d: Drilling,
    s: FormationSettings,
) -> tuple[FormationState, FormationEvent | None]:
    """The CUSUMs advanced by ``x`` (the span ending at ``t_s``; ``span_s`` long), and the
    alarm, at ``t_event_s``, when one of them reaches the threshold."""
    assert st.baseline is not None
    wob_0 = st.baseline.mean[WOB]
    if abs(x[WOB] / wob_0 - 1.0) > s.wob_moved_rel:
        # the WOB is moving before the set-point change is recognized: learn anew after it
        return _resettle(st, t_event_s, s), None
    if in_ss and abs(x[RPM] / st.baseline.mean[RPM] - 1.0) > s.slip_moved_rel:
        return evolve(st, t_prev_s=None), None  # an atypical cycle: not comparable
    dt = t_s - (st.t_prev_s if st.t_prev_s is not None else t_s)
    cusums = tuple(
        None if c is None or not math.isfinite(x[i]) else c.update(t_s, dt, x[i])
        for c, i in zip(st.cusums, DETECTED, strict=True)
    )
    st = evolve(st, cusums=cusums, t_prev_s=t_s)
    best: tuple[float, float, float] | None = None  # (confidence, t_change, g)
    for c, i in zip(cusums, DETECTED, strict=True):
        if c is None:
            continue
        for g, t0, total, n in (
            (c.g_pos, c.t0_pos_s, c.sum_pos, c.n_pos),
            (c.g_neg, c.t0_neg_s, c.sum_neg, c.n_neg),
        ):
            if g < s.threshold_rel_s or n == 0:
                continue
            sd_rel = st.baseline.std[i] / abs(st.baseline.mean[i])
            n_eff = max(1.0, (t_s - t0) / span_s)
            z = abs(total / n) * math.sqrt(n_eff) / max(sd_rel, 1e-9)
            conf = math.erf(z / math.sqrt(2.0))
            if best is None or conf > best[0]:
                best = (conf, t0, g)
    if best is None:
        return st, None
    q = _quantities(st.baseline, x, d.mu_name)
    changed = tuple(
        name for name, e in q.items() if abs(e.get("change_pct", 0.0)) >= s.changed_rel * 100
    )
    depth = d.depth_m
    if d.depth_m is not None and d.rop_m_s:
        depth = max(0.0, d.depth_m - d.rop_m_s * (t_event_s - best[1]))
    event = FormationEvent("raised", t_event_s, best[1], best[0], depth, q, changed, d.mu_name)
    return evolve(_resettle(st, t_event_s, s), alarmed=True), event


def _resettle(st: FormationState, t_s: float, s: FormationSettings) -> FormationState:
    """Learn anew: wait (``settle_s``, or ``settle_cycles`` in stick-slip), then learn."""
    return evolve(st, phase="settle", phase_until_s=t_s + s.settle_s, learnt=(), phase_cycles=0)
