"""Repair of flagged samples of a rate channel that keeps its integral.

A speed sample is the mean over the interval that ends at it (encoder counts differenced, or
a box-averaged sensor), so the integral of the samples is the angle turned, and that angle
is real even where a sample is not: a glitch that moves counts from one interval to the
next shows as a dip and a rebound. Dropping the flagged samples and interpolating across
them adds the dip's angle back as if the shaft had turned at its neighbours' speed, which
biases the mean speed (on a stick-slip log, the top speed runs ahead of the bit). Here each
run of flagged samples, widened on both sides until the mean rate over the window is at
least ``floor``, is replaced by that mean: the integral at the window's ends, and so
everywhere outside it, is unchanged.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from replay import ReplayError

# The flag an importer sets on a sample it knows to be a glitch.
SPIKE_FLAG = "spike"


def runs(mask: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The start and the stop (one past its end) index of every run of True in ``mask``."""
    m = np.asarray(mask, dtype=bool).astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], m, [0]])))
    return edges[::2], edges[1::2]


def keep_integral(
    t_s: ArrayLike, rate: ArrayLike, flagged: ArrayLike, floor: float = 0.0
) -> np.ndarray:
    """``rate`` with every flagged run replaced by the constant that carries its integral
    over the smallest symmetric widening of the run whose mean is at least ``floor`` (the
    whole record at most; then its mean, whatever it is)."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(rate, dtype=float).copy()
    bad = np.asarray(flagged, dtype=bool)
    if not (t.shape == y.shape == bad.shape and t.ndim == 1):
        raise ReplayError("repair needs one time, one value and one flag per sample")
    if t.size < 2 or not bad.any():
        return y
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    for a, b in zip(*runs(bad), strict=True):
        lo, hi = a, b  # window [lo, hi)
        while True:
            mean = float(np.sum(y[lo:hi] * dt[lo:hi]) / np.sum(dt[lo:hi]))
            if mean >= floor or (lo == 0 and hi == t.size):
                break
            lo, hi = max(lo - 1, 0), min(hi + 1, t.size)
        y[lo:hi] = mean
    return y
