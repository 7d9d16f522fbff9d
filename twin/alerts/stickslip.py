"""Stick-slip severity: rolling index, dominant frequency, classes with hysteresis, advice.

* SS(%) = (max - min bit RPM) / (2 SRPM) * 100 over the window (seed 000_51bd42a042b0634d
  Eq. 6, ``twin.analysis.stick_slip.stick_slip_index_pct``); ``convention="mean"`` divides by
  twice the mean bit speed instead.
* Window W = ``periods_per_window`` / f_dom, clamped to [min_window_s, max_window_s], where
  f_dom is the dominant frequency of the bit speed (peak of its spectrum over the last
  ``freq_span_s``); ``default_window_s`` (20 s, as NORCE's simulator) while none stands out.
  The window never reaches back past a set-point change plus a settling time
  (``settle_periods`` periods, at most and by default ``settle_default_s``), so the bit's
  response to a new set point is not read as stick-slip; a bit that comes to a stop after
  the change (a stick phase begins, ``twin.analysis.stick_slip``) ends the settling at once,
  and the window then reaches back to the change.
* Class: none < mild_pct <= mild < moderate_pct <= moderate < severe_pct <= severe. A class
  is taken once the index has called for a move that way for ``hold_periods`` periods
  (``hold_default_s`` while no period is known); a lower class only once the index is
  ``hysteresis_pct`` below the threshold of the current one. A window in which the bit is
  stuck throughout counts as severe (the index of a stopped bit is 0). The alert is raised when the
  class reaches ``raise_class`` and cleared when it falls below it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from replay.units import RAD_S_PER_RPM
from twin.alerts import AlertError
from twin.alerts.rolling import Rolling
from twin.analysis.stability import StabilityMap
from twin.analysis.stick_slip import CONVENTIONS, stick_phases, stick_slip_index_pct
from twin.frozen import evolve

CLASSES = ("none", "mild", "moderate", "severe")
FREQ_GRID_HZ = 20.0  # bit speed resampled to this rate for the spectrum
STABLE_PCT = 25.0  # map points below this SS(%) count as stable for advice


@dataclass(frozen=True)
class StickSlipSettings:
    convention: str = "srpm"
    mild_pct: float = 25.0
    moderate_pct: float = 50.0
    severe_pct: float = 100.0
    hysteresis_pct: float = 10.0
    raise_class: str = "moderate"
    hold_periods: float = 0.35
    hold_default_s: float = 0.5
    default_window_s: float = 20.0
    periods_per_window: float = 1.5
    min_window_s: float = 0.5
    max_window_s: float = 60.0
    freq_span_s: float = 60.0
    freq_band_hz: tuple[float, float] = (0.03, 5.0)
    freq_min_span_s: float = 10.0  # a shorter record keeps the last frequency
    freq_min_amplitude_pct: float = 10.0  # of SRPM: weaker oscillations set no window
    freq_every_s: float = 1.0
    eval_every_s: float = 0.1
    settle_periods: float = 1.0
    settle_default_s: float = 1.0
    min_span_s: float = 1.0  # data an index needs while no period is known
    stick_rpm: float = 3.0  # the bit sticks below max(stick_rpm, stick_rel * SRPM)
    stick_rel: float = 0.05
    update_every_s: float = 10.0

    def __post_init__(self) -> None:
        if self.convention not in CONVENTIONS:
            raise AlertError(
                f"stick-slip convention must be one of {', '.join(CONVENTIONS)}, "
                f"got {self.convention!r}"
            )
        if self.raise_class not in CLASSES[1:]:
            raise AlertError(
                f"raise class must be one of {', '.join(CLASSES[1:])}, got {self.raise_class!r}"
            )
        if not 0 < self.mild_pct < self.moderate_pct < self.severe_pct:
            raise AlertError(
                f"class thresholds must increase: mild {self.mild_pct}, "
                f"moderate {self.moderate_pct}, severe {self.severe_pct} %"
            )
        if not 0 <= self.hysteresis_pct < self.mild_pct:
            raise AlertError(f"hysteresis {self.hysteresis_pct} % must lie in [0, mild_pct)")
        if not 0 < self.min_window_s <= self.default_window_s <= self.max_window_s:
            raise AlertError(
                f"windows must satisfy 0 < min {self.min_window_s} <= default "
                f"{self.default_window_s} <= max {self.max_window_s} s"
            )

    @property
    def thresholds(self) -> tuple[float, float, float]:
        return (self.mild_pct, self.moderate_pct, self.severe_pct)

    @property
    def raise_level(self) -> int:
        return CLASSES.index(self.raise_class)


def class_of(ss_pct: float, s: StickSlipSettings) -> int:
    return sum(ss_pct >= th for th in s.thresholds)


def next_class(ss_pct: float, current: int, s: StickSlipSettings) -> int:
    """The class the index calls for from ``current``: up at once, down with hysteresis."""
    raw = class_of(ss_pct, s)
    if raw >= current:
        return raw
    level = current
    while level > raw and ss_pct < s.thresholds[level - 1] - s.hysteresis_pct:
        level -= 1
    return level


def dominant_frequency_hz(
    t_s: np.ndarray, omega_rad_s: np.ndarray, band_hz: tuple[float, float], min_amplitude: float
) -> float | None:
    """Frequency of the spectral peak of the bit speed in ``band_hz``, or None if it is weak.

    The speed is resampled on a regular grid, Hann-windowed and zero-padded; a peak counts
    when its amplitude is at least ``min_amplitude`` (rad/s) and at least four times the
    median of the band, and it lies above two cycles per record.
    """
    if t_s.size < 8:
        return None
    span = float(t_s[-1] - t_s[0])
    fs = min(FREQ_GRID_HZ, (t_s.size - 1) / span) if span > 0 else 0.0
    if fs <= 0 or span * fs < 8:
        return None
    grid = t_s[0] + np.arange(int(span * fs) + 1) / fs
    x = np.interp(grid, t_s, omega_rad_s)
    win = np.hanning(x.size)
    x = (x - x.mean()) * win
    nfft = 4 * (1 << math.ceil(math.log2(x.size)))
    amp = 2.0 * np.abs(np.fft.rfft(x, nfft)) / win.sum()
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    lo, hi = max(band_hz[0], 2.0 / span), min(band_hz[1], 0.45 * fs)
    band = np.flatnonzero((f >= lo) & (f <= hi) & (f > 0))
    band = band[band < f.size - 1]
    if band.size < 3:
        return None
    i = int(band[np.argmax(amp[band])])
    if amp[i] < min_amplitude or amp[i] < 4.0 * float(np.median(amp[band])):
        return None
    a, b, c = amp[i - 1], amp[i], amp[i + 1]  # parabolic interpolation of the peak
    den = a - 2 * b + c
    shift = min(0.5, max(-0.5, 0.5 * (a - c) / den)) if den < 0 else 0.0
    return float((i + shift) * fs / nfft)


@dataclass(frozen=True)
class Evaluation:
    """One evaluation of the index over the window ending at ``t_s``."""

    t_s: float
    ss_pct: float
    klass: int
    stick_fraction: float
    freq_hz: float | None
    window_s: float
    srpm_rad_s: float
    bit_rad_s_min: float
    bit_rad_s_max: float

    def metrics(self) -> dict[str, float]:
        out = {
            "ss_pct": self.ss_pct,
            "stick_time_fraction": self.stick_fraction,
            "window_s": self.window_s,
            "srpm_rpm": self.srpm_rad_s / RAD_S_PER_RPM,
            "bit_rpm_min": self.bit_rad_s_min / RAD_S_PER_RPM,
            "bit_rpm_max": self.bit_rad_s_max / RAD_S_PER_RPM,
        }
        if self.freq_hz is not None:
            out["dominant_frequency_hz"] = self.freq_hz
            out["period_s"] = 1.0 / self.freq_hz
        return out


@dataclass(frozen=True)
class StickSlipState:
    samples: Rolling = field(default_factory=lambda: Rolling(2))  # omega (rad/s), stick (0/1)
    next_eval_s: float = -math.inf
    next_freq_s: float = -math.inf
    freq_hz: float | None = None
    klass: int = 0
    candidate: int = 0
    candidate_since_s: float = -math.inf
    last: Evaluation | None = None
    stopped_after_s: float | None = None  # the set-point change the bit has stopped since

    @property
    def period_s(self) -> float | None:
        return None if self.freq_hz is None else 1.0 / self.freq_hz

    def window_s(self, s: StickSlipSettings) -> float:
        if self.freq_hz is None:
            return s.default_window_s
        return min(max(s.periods_per_window / self.freq_hz, s.min_window_s), s.max_window_s)

    def settle_s(self, s: StickSlipSettings) -> float:
        p = self.period_s
        return s.settle_default_s if p is None else min(s.settle_default_s, s.settle_periods * p)

    def hold_s(self, s: StickSlipSettings) -> float:
        p = self.period_s
        return s.hold_default_s if p is None else max(2 * s.eval_every_s, s.hold_periods * p)


def push(st: StickSlipState, t_s: float, omega_rad_s: float, stick: float) -> StickSlipState:
    return evolve(st, samples=st.samples.push(t_s, omega_rad_s, stick))


def stick_threshold_rad_s(srpm_rad_s: float, s: StickSlipSettings) -> float:
    return max(s.stick_rpm * RAD_S_PER_RPM, s.stick_rel * srpm_rad_s)


def stopped_since(samples: Rolling, t_s: float, srpm_rad_s: float, s: StickSlipSettings) -> bool:
    """Whether the bit came to a stop after ``t_s``: a stick phase begins after it. The bit's
    response to a new set point swings about it, while a bit that stops again is in
    stick-slip, however recent the change."""
    rows = samples.since(t_s)
    if rows.shape[0] < 2:
        return False
    phases = stick_phases(rows[:, 0], rows[:, 1], stick_threshold_rad_s(srpm_rad_s, s))
    return bool(np.any(phases.starts_s > rows[0, 0]))


def evaluate(
    st: StickSlipState,
    t_s: float,
    srpm_rad_s: float | None,
    t_change_s: float,
    s: StickSlipSettings,
) -> StickSlipState:
    """Index, frequency and class at ``t_s`` when an evaluation is due (else unchanged)."""
    if t_s < st.next_eval_s:
        return st
    fresh_from = t_change_s + st.settle_s(s)
    samples = st.samples.seal(t_s - max(s.freq_span_s, s.max_window_s))
    st = evolve(st, samples=samples, next_eval_s=t_s + s.eval_every_s)
    # once seen, a stop since the change stays a fact until the next change
    stopped = st.stopped_after_s is not None and st.stopped_after_s == t_change_s
    if (
        not stopped
        and t_s < fresh_from + s.max_window_s
        and srpm_rad_s is not None
        and stopped_since(samples, t_change_s, srpm_rad_s, s)
    ):
        stopped = True
        st = evolve(st, stopped_after_s=t_change_s)
    settling = t_s < fresh_from and not stopped
    if srpm_rad_s is None or srpm_rad_s <= 0 or (settling and st.klass == 0):
        return st
    if t_s >= st.next_freq_s and not settling:
        rows = samples.since(max(t_s - s.freq_span_s, fresh_from))
        st = evolve(st, next_freq_s=t_s + s.freq_every_s)
        # A short record since a set-point change tells harmonics from the fundamental
        # badly: keep the last frequency until there is enough of it.
        if rows.shape[0] and rows[-1, 0] - rows[0, 0] >= s.freq_min_span_s:
            min_amp = s.freq_min_amplitude_pct / 100.0 * srpm_rad_s
            freq = dominant_frequency_hz(rows[:, 0], rows[:, 1], s.freq_band_hz, min_amp)
            st = evolve(st, freq_hz=freq)
    window = st.window_s(s)
    # While the bit settles on a new set point the class may only fall (the index against
    # the new SRPM), so the response to the step is never read as stick-slip.
    # once the bit has stopped after the change, the response to it was stick-slip already
    since = t_change_s if stopped else fresh_from
    rows = samples.since(t_s - window if settling else max(t_s - window, since))
    needed = min(window, st.period_s or s.min_span_s)
    if rows.shape[0] < 2 or rows[-1, 0] - rows[0, 0] < 0.9 * needed:
        return st
    omega = rows[:, 1]
    if s.convention == "mean" and float(np.mean(omega)) <= 0:
        return st
    rpm = omega / RAD_S_PER_RPM
    ss = stick_slip_index_pct(
        rpm, srpm_rad_s / RAD_S_PER_RPM if s.convention == "srpm" else float(np.mean(rpm))
    )
    stick = rows[:, 2]
    if stick.min() > 0.5:  # the bit stood still all the window: it stops, severe by definition
        ss = max(ss, s.severe_pct)
    target = next_class(ss, st.klass, s)
    if settling:
        target = min(target, st.klass)
    if target == st.klass:
        st = evolve(st, candidate=st.klass, candidate_since_s=t_s)
    elif st.candidate != st.klass and (target > st.klass) == (st.candidate > st.klass):
        # still moving the same way: the hold runs on, the class goes where the index is now
        st = evolve(st, candidate=target)
        if t_s - st.candidate_since_s >= st.hold_s(s):
            st = evolve(st, klass=target)
    else:
        st = evolve(st, candidate=target, candidate_since_s=t_s)
    ev = Evaluation(
        t_s=t_s,
        ss_pct=ss,
        klass=st.klass,
        stick_fraction=float(np.mean(stick)),
        freq_hz=st.freq_hz,
        window_s=window,
        srpm_rad_s=srpm_rad_s,
        bit_rad_s_min=float(omega.min()),
        bit_rad_s_max=float(omega.max()),
    )
    return evolve(st, last=ev)


# ---------------------------------------------------------------- advice from a stability map


def load_map(path: str | Path) -> StabilityMap:
    """A ``twin map`` result (map.json): grid ``srpm_rpm`` x ``wob_n`` of ``ss_pct``."""
    import json

    p = Path(path)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except OSError as err:
        raise AlertError(f"{p}: cannot read the stability map: {err.strerror}") from err
    except json.JSONDecodeError as err:
        raise AlertError(f"{p}: not JSON: {err}") from err
    try:
        srpm = [float(v) for v in d["srpm_rpm"]]
        wob = [float(v) for v in d["wob_n"]]
        ss = [[float(v) for v in row] for row in d["ss_pct"]]
    except (KeyError, TypeError, ValueError) as err:
        raise AlertError(f"{p}: a stability map needs srpm_rpm, wob_n and ss_pct: {err}") from err
    if len(ss) != len(wob) or any(len(row) != len(srpm) for row in ss):
        raise AlertError(
            f"{p}: ss_pct must have {len(wob)} rows (wob_n) of {len(srpm)} values (srpm_rpm)"
        )
    if d.get("convention", "srpm") != "srpm":
        raise AlertError(f"{p}: convention = {d['convention']!r}: advice needs an srpm map")
    return StabilityMap(
        srpm,
        wob,
        ss,
        str(d.get("start", "")),
        float(d.get("duration_s", 0.0)),
        float(d.get("window_s", 0.0)),
        dict(d.get("rig", {})),
        dict(d.get("model", {})),
    )


def advice(smap: StabilityMap, srpm_rpm: float, wob_n: float) -> list[dict[str, Any]]:
    """Nearest stable map points: raise/lower RPM at this WOB, lower/raise WOB at this RPM,
    and the nearest stable point overall (distance in grid-range units)."""
    srpm = np.asarray(smap.srpm_rpm)
    wob = np.asarray(smap.wob_n)
    ss = np.asarray(smap.ss_pct)
    stable = ss < STABLE_PCT
    i = int(np.argmin(np.abs(wob - wob_n)))
    j = int(np.argmin(np.abs(srpm - srpm_rpm)))
    out: list[dict[str, Any]] = []

    def add(action: str, ii: int, jj: int, text: str) -> None:
        out.append(
            {
                "action": action,
                "srpm_rpm": float(srpm[jj]),
                "wob_n": float(wob[ii]),
                "ss_pct": float(ss[ii, jj]),
                "text": text,
            }
        )

    up = [jj for jj in range(j + 1, srpm.size) if stable[i, jj]]
    if up:
        add("raise_rpm", i, up[0], f"raise RPM to {srpm[up[0]]:g}")
    down_w = [ii for ii in range(i - 1, -1, -1) if stable[ii, j]]
    if down_w:
        add("lower_wob", down_w[0], j, f"lower WOB to {wob[down_w[0]]:g} N")
    if not out:
        down = [jj for jj in range(j - 1, -1, -1) if stable[i, jj]]
        if down:
            add("lower_rpm", i, down[0], f"lower RPM to {srpm[down[0]]:g}")
        up_w = [ii for ii in range(i + 1, wob.size) if stable[ii, j]]
        if up_w:
            add("raise_wob", up_w[0], j, f"raise WOB to {wob[up_w[0]]:g} N")
    if stable.any() and not out:
        ds = np.ptp(srpm) or 1.0
        dw = np.ptp(wob) or 1.0
        ii, jj = np.nonzero(stable)
        k = int(np.argmin(((srpm[jj] - srpm_rpm) / ds) ** 2 + ((wob[ii] - wob_n) / dw) ** 2))
        add("move", int(ii[k]), int(jj[k]), f"move to {srpm[jj[k]]:g} rpm, {wob[ii[k]]:g} N")
    return out
