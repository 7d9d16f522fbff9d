"""Scoring alerts against the ``truth`` topic of a generated log.

Truth index: SS(t) over the truth bit speed in [t - P, t] against the surface speed set
point, P the dominant stick-slip period of the truth bit speed. A stick-slip episode is a
stretch with SS >= ``onset_pct`` (gaps under 2 P merged) lasting at least 2 P (shorter ones
are the bit following a set-point step, not stick-slip); onset is its first such time and
its end the last. Raise and clear delays are counted in periods P.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from replay.channels import top_speed_reference_rpm
from replay.mcaplog import Log
from replay.topics import SURFACE, TRUTH
from replay.units import RAD_S_PER_RPM
from twin.alerts import AlertError
from twin.alerts.stickslip import CLASSES, StickSlipSettings, class_of, dominant_frequency_hz
from twin.analysis.stick_slip import stick_slip_index_pct


@dataclass(frozen=True)
class Truth:
    t_s: np.ndarray
    ss_pct: np.ndarray
    period_s: float

    def klass(self, s: StickSlipSettings) -> np.ndarray:
        return np.array([class_of(v, s) for v in self.ss_pct])


@dataclass(frozen=True)
class Episode:
    onset_s: float
    end_s: float


def truth_index(log: Log, t0_ns: int) -> Truth:
    """Truth SS(%) on the truth time stamps (see module doc)."""
    rows = [json.loads(m.data) for m in log.of_topic(TRUTH.name)]
    surf = [json.loads(m.data) for m in log.of_topic(SURFACE.name)]
    if not rows or not surf:
        raise AlertError(f"{log.path}: scoring needs truth and surface messages")
    t = (np.array([r["t_ns"] for r in rows]) - t0_ns) * 1e-9
    rpm = np.array([r["bit_rpm"] for r in rows])
    ts = (np.array([r["t_ns"] for r in surf]) - t0_ns) * 1e-9
    sp = np.array([top_speed_reference_rpm(r) for r in surf], dtype=float)
    srpm = np.interp(t, ts, sp)
    f = dominant_frequency_hz(t, rpm * RAD_S_PER_RPM, (0.03, 10.0), 0.0)
    if f is None:
        raise AlertError(f"{log.path}: no dominant frequency in the truth bit speed")
    period = 1.0 / f
    lo = np.searchsorted(t, t - period)
    ss = np.empty_like(t)
    for i, j in enumerate(lo):
        w = rpm[j : i + 1]
        ss[i] = stick_slip_index_pct(w, max(srpm[i], 1e-9))
    return Truth(t, ss, period)


def episodes(truth: Truth, onset_pct: float = 50.0, skip_s: float = 5.0) -> list[Episode]:
    on = (truth.ss_pct >= onset_pct) & (truth.t_s >= skip_s)
    idx = np.flatnonzero(on)
    out: list[Episode] = []
    for i in idx:
        t = float(truth.t_s[i])
        if out and t - out[-1].end_s < 2 * truth.period_s:
            out[-1] = Episode(out[-1].onset_s, t)
        else:
            out.append(Episode(t, t))
    return [e for e in out if e.end_s - e.onset_s >= 2 * truth.period_s]


def class_accuracy(
    record: dict[str, Any], truth: Truth, s: StickSlipSettings, t_end_s: float
) -> float:
    """Fraction of the alert's active time whose class matches the truth class."""
    marks = record["evidence"]["classes"]
    t1 = record["t_clear_s"] if record["t_clear_s"] is not None else t_end_s
    sel = (truth.t_s >= record["t_raise_s"]) & (truth.t_s < t1)
    if not sel.any():
        return 0.0
    times = np.array([m[0] for m in marks])
    levels = np.array([CLASSES.index(m[1]) for m in marks])
    ours = levels[np.clip(np.searchsorted(times, truth.t_s[sel], side="right") - 1, 0, None)]
    return float(np.mean(ours == truth.klass(s)[sel]))
