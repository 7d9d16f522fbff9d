"""Flagged speed samples repaired keeping the angle they carry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from replay import ReplayError
from replay.importers.ufrj import load_channels, spike_mask
from replay.repair import keep_integral


def test_a_dip_is_spread_over_the_smallest_window_that_keeps_the_angle() -> None:
    t = np.arange(200) * 1e-3
    y = np.full(t.size, 50.0)
    y[100:110] = -100.0  # counts moved: the angle of the dip is real
    bad = y < 0
    fixed = keep_integral(t, y, bad)
    changed = np.flatnonzero(fixed != y)
    assert fixed.min() >= 0.0
    # the angle is the same after the window, so everywhere outside it
    angle, angle_fixed = np.cumsum(y), np.cumsum(fixed)
    outside = np.ones(t.size, dtype=bool)
    outside[changed.min() : changed.max()] = False
    assert angle_fixed[outside] == pytest.approx(angle[outside], abs=1e-9)
    # the window is the run widened symmetrically, no wider than it needs
    assert (changed.min(), changed.max()) == (90, 119)
    assert fixed[90] == pytest.approx(0.0, abs=1e-9)
    # a drop and interpolation would have added the dip's angle back
    dropped = np.interp(t, t[~bad], y[~bad])
    assert dropped.sum() - y.sum() == pytest.approx(1500.0)


def test_a_record_that_never_reaches_the_floor_takes_its_mean() -> None:
    t = np.arange(10.0)
    y = np.array([-1.0] * 10)
    assert keep_integral(t, y, y < 0).tolist() == [-1.0] * 10
    assert keep_integral(t, y, np.zeros(10, dtype=bool)).tolist() == y.tolist()
    with pytest.raises(ReplayError, match="one flag per sample"):
        keep_integral(t, y, np.zeros(9, dtype=bool))


def test_the_ufrj_top_speed_keeps_the_bit_s_mean_speed(ufrj_mat: Path) -> None:
    # over the whole log the bit turns as far as the top: the glitches carry real angle
    ch = load_channels(ufrj_mat)
    bad = spike_mask(ch["top_rpm"], ch["t_s"])
    fixed = keep_integral(ch["t_s"], ch["top_rpm"], bad)
    dt = np.diff(ch["t_s"])
    assert np.sum(fixed[1:] * dt) == pytest.approx(np.sum(ch["top_rpm"][1:] * dt), rel=1e-9)
    assert fixed.min() >= 0.0
    assert fixed.mean() == pytest.approx(ch["bit_rpm"].mean(), abs=0.1)
    dropped = np.interp(ch["t_s"], ch["t_s"][~bad], ch["top_rpm"][~bad])
    assert dropped.mean() - ch["bit_rpm"].mean() > 2.0
