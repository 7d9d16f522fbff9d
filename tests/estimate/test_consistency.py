"""The filter's health check names what is wrong: a non-finite state, a negative
variance, or innovations too large for their covariance over a full window."""

from __future__ import annotations

import numpy as np

from twin.estimate.config import FilterConfig
from twin.estimate.consistency import NO_WINDOW, problem

CONFIG = FilterConfig(nis_window=4, nis_reinit_factor=8.0)


def test_nis_window_keeps_the_last_values_and_their_mean() -> None:
    w = NO_WINDOW
    for nis in (1.0, 2.0, 3.0, 4.0, 5.0):
        w = w.add(nis, 2, 4)
    assert list(w.values) == [2.0, 3.0, 4.0, 5.0] and w.mean == 3.5 and w.dof == 2
    assert len(NO_WINDOW.values) == 0  # never changed in place


def test_problems_name_themselves() -> None:
    xa, p = np.ones(3), np.eye(3)
    assert problem(xa, p, {}, "surface", CONFIG) == ""
    assert problem(np.array([1.0, np.inf, 0.0]), p, {}, "surface", CONFIG) == (
        "non-finite state or covariance"
    )
    assert problem(xa, np.diag([1.0, -1e-9, 1.0]), {}, "surface", CONFIG) == "negative variance"
    w = NO_WINDOW
    for _ in range(3):
        w = w.add(100.0, 2, 4)
    assert problem(xa, p, {"surface": w}, "surface", CONFIG) == ""  # window not full yet
    w = w.add(100.0, 2, 4)
    assert problem(xa, p, {"surface": w}, "downhole", CONFIG) == ""
    assert problem(xa, p, {"surface": w}, "surface", CONFIG) == (
        "surface NIS mean 100 over 4 updates > 8 x dof 2"
    )
