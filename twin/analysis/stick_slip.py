"""The stick-slip index (how far the bit speed swings over a window, against a reference)
and the stick phases of a bit-speed record."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from replay.repair import runs
from twin.errors import TwinError

# The reference speed: the surface set point SRPM (the seed's) or the window's mean bit
# speed (industry simulators').
CONVENTIONS = ("srpm", "mean")


def stick_slip_index_pct(speed: ArrayLike, reference: float) -> float:
    """SS(%) = (max - min) / (2 reference) * 100 over a window of bit speeds
    (seed 000_51bd42a042b0634d Eq. 6, reference SRPM); speeds and reference in one unit."""
    x = np.asarray(speed, dtype=float)
    if x.size == 0:
        raise TwinError("stick-slip index of an empty window")
    if not reference > 0:
        raise TwinError(f"stick-slip index needs a positive reference speed, got {reference}")
    return float((x.max() - x.min()) / (2.0 * reference) * 100.0)


@dataclass(frozen=True)
class StickPhases:
    """The stick phases of a bit-speed record: each as (start, end) in s, the end being
    the first sample moving again; ``censored`` marks phases cut by the record's ends."""

    starts_s: np.ndarray
    ends_s: np.ndarray
    censored: np.ndarray  # bool per phase
    span_s: float  # the record's span

    @property
    def fraction(self) -> float:
        """Share of the record's time the bit is stuck."""
        return float(np.sum(self.ends_s - self.starts_s) / self.span_s) if self.span_s > 0 else 0.0

    @property
    def mean_duration_s(self) -> float:
        """Mean duration of the complete phases (0 when none is complete)."""
        whole = ~self.censored
        return float(np.mean((self.ends_s - self.starts_s)[whole])) if whole.any() else 0.0

    @property
    def count(self) -> int:
        return int(self.starts_s.size)

    def mask(self, t_s: ArrayLike) -> np.ndarray:
        """True at the times that fall inside a stick phase."""
        t = np.asarray(t_s, dtype=float)
        i = np.searchsorted(self.starts_s, t, side="right") - 1
        inside = i >= 0
        inside[inside] = t[inside] < self.ends_s[i[inside]]
        return inside


def stick_phases(
    t_s: ArrayLike,
    omega_rad_s: ArrayLike,
    enter_rad_s: float,
    leave_rad_s: float | None = None,
    min_stick_s: float | None = None,
    min_slip_s: float | None = None,
) -> StickPhases:
    """Stick phases with hysteresis and minimum durations, so that sensor noise neither
    breaks a stick phase into pieces nor makes one of a slip through zero.

    The bit sticks when |omega| falls below ``enter_rad_s`` and moves again only when it
    rises above ``leave_rad_s`` (default twice ``enter_rad_s``), a Schmitt trigger. A slip
    shorter than ``min_slip_s`` joins its neighbours; a stick shorter than ``min_stick_s``
    does not count. Both default to three sample intervals: a phase two samples long is
    what a noise excursion of the other side gives. Seed 003_9ed0fe971ef462ea counts stick
    when the disc speed is about zero (Ch. 3, mean stick duration of Table 4.2).
    """
    t = np.asarray(t_s, dtype=float)
    w = np.abs(np.asarray(omega_rad_s, dtype=float))
    if t.shape != w.shape or t.ndim != 1:
        raise TwinError("stick phases need one time and one speed per sample")
    leave = 2.0 * enter_rad_s if leave_rad_s is None else leave_rad_s
    if not 0 < enter_rad_s <= leave:
        raise TwinError(
            f"stick thresholds need 0 < enter <= leave, got {enter_rad_s!r}, {leave!r} rad/s"
        )
    empty = StickPhases(np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool), 0.0)
    if t.size < 2:
        return empty
    interval = float(np.median(np.diff(t)))
    min_stick = 3 * interval if min_stick_s is None else min_stick_s
    min_slip = 3 * interval if min_slip_s is None else min_slip_s
    # Schmitt trigger: each sample takes the state of the last sample outside the band
    decided = np.where(w < enter_rad_s, 1, np.where(w > leave, 0, -1))
    last = np.maximum.accumulate(np.where(decided >= 0, np.arange(t.size), 0))
    stuck = np.where(decided[last] >= 0, decided[last], 0).astype(bool)
    first, stop = runs(stuck)  # stop: index of the first moving sample
    starts = t[first]
    ends = t[np.minimum(stop, t.size - 1)]
    cut = (first == 0) | (stop >= t.size)
    if starts.size > 1:  # join sticks across slips too short to be real
        keep = np.concatenate([[True], starts[1:] - ends[:-1] >= min_slip])
        heads = np.flatnonzero(keep)
        ends = np.maximum.reduceat(ends, heads)
        cut = np.logical_or.reduceat(cut, heads)
        starts = starts[keep]
    long_enough = ends - starts >= min_stick
    return StickPhases(starts[long_enough], ends[long_enough], cut[long_enough], t[-1] - t[0])


def cycle_index_pct(
    t_s: ArrayLike, speed: ArrayLike, phases: StickPhases, reference: float
) -> float | None:
    """The stick-slip index of the typical cycle: the median over complete cycles (one
    stick onset to the next) of seed 000_51bd42a042b0634d Eq. 6, (max - min) / (2
    reference) * 100. Over a long window Eq. 6 is set by its single most extreme sample
    (one hard cycle, one noise peak); the median cycle is what a crew sees again and again.
    None when the record holds fewer than two stick onsets (no complete cycle)."""
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(speed, dtype=float)
    if phases.count < 2:
        return None
    heads = np.searchsorted(t, phases.starts_s)
    per_cycle = [stick_slip_index_pct(x[a:b], reference) for a, b in itertools.pairwise(heads)]
    return float(np.median(per_cycle))
