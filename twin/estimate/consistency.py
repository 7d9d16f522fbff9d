"""The filter's health check: a finite state and covariance, and innovations consistent
with their covariance (the windowed mean NIS of each sensor near its degrees of freedom);
a failed check re-initializes the filter."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from twin.estimate.config import FilterConfig


@dataclass(frozen=True)
class NisWindow:
    """Moving window of NIS values of one sensor (its array never changed in place)."""

    values: np.ndarray = field(default_factory=lambda: np.empty(0))
    dof: int = 0
    mean: float = 0.0  # of ``values`` (0 when empty)

    def add(self, nis: float, dof: int, n: int) -> NisWindow:
        values = np.concatenate((self.values, (nis,)))[-n:]
        # np.mean's pairwise sum and division, without its dispatch
        return NisWindow(values, dof, float(np.add.reduce(values)) / len(values))


NO_WINDOW = NisWindow()


def problem(
    xa: np.ndarray,
    p: np.ndarray,
    windows: Mapping[str, NisWindow],
    stream: str,
    config: FilterConfig,
) -> str:
    """What is wrong with the filter after an update of ``stream`` ("" when nothing)."""
    # a sum is finite only when every term is (an overflow to inf is a failure too)
    if not math.isfinite(float(np.add.reduce(xa) + np.add.reduce(p, axis=None))):
        return "non-finite state or covariance"
    if p.diagonal().min() < 0:
        return "negative variance"
    w = windows.get(stream)
    n = config.nis_window
    if w is not None and len(w.values) >= n and w.mean > config.nis_reinit_factor * w.dof:
        return f"{stream} NIS mean {w.mean:.3g} over {n} updates > " + (
            f"{config.nis_reinit_factor:g} x dof {w.dof}"
        )
    return ""
