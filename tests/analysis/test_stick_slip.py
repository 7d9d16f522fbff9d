"""The stick-slip index (seed 000 Eq. 6) against the set point and against the mean speed;
stick phases and the cycle index on noisy records."""

from __future__ import annotations

import numpy as np
import pytest

from twin.analysis.stick_slip import cycle_index_pct, stick_phases, stick_slip_index_pct
from twin.errors import TwinError


def test_stick_slip_index_against_set_point_and_mean() -> None:
    rpm = np.array([0.0, 120.0, 300.0, 120.0])
    assert stick_slip_index_pct(rpm, 120.0) == pytest.approx(300.0 / 240.0 * 100)
    assert stick_slip_index_pct(rpm, float(np.mean(rpm))) == pytest.approx(300.0 / 270.0 * 100)
    assert stick_slip_index_pct([2.0] * 5, 19.1) == 0.0


@pytest.mark.parametrize(("speed", "reference"), [([], 120.0), ([1.0, 2.0], 0.0)])
def test_stick_slip_index_refuses_an_empty_window_and_no_reference(
    speed: list[float], reference: float
) -> None:
    with pytest.raises(TwinError, match="stick-slip index"):
        stick_slip_index_pct(speed, reference)


RATE_HZ = 50.0
STICK_S, SLIP_S = 2.0, 4.0


def _cycles(peaks_rad_s: list[float], noise: float = 0.0, seed: int = 0) -> tuple:
    """Stick 2 s at rest, then a 4 s half-sine slip to each peak, sampled at 50 Hz."""
    dt = 1.0 / RATE_HZ
    parts = []
    for peak in peaks_rad_s:
        parts.append(np.zeros(round(STICK_S / dt)))
        parts.append(peak * np.sin(np.pi * np.arange(1, round(SLIP_S / dt)) * dt / SLIP_S))
    w = np.concatenate(parts)
    w = w + np.random.default_rng(seed).normal(0.0, noise, w.size) if noise else w
    return np.arange(w.size) * dt, w


def test_noise_neither_splits_a_stick_phase_nor_shortens_it() -> None:
    # 0.1 rad/s noise (1 rpm, a downhole sub's) on a bit at rest for 2 s of every 6 s
    t, w = _cycles([20.0] * 10, noise=0.1)
    phases = stick_phases(t, w, enter_rad_s=0.2)
    assert phases.count == 10
    assert phases.censored.tolist() == [True] + [False] * 9
    # the slip's slow start below the leave threshold belongs to the stick as measured
    assert phases.mean_duration_s == pytest.approx(STICK_S, abs=0.1)
    assert phases.fraction == pytest.approx(STICK_S / (STICK_S + SLIP_S), abs=0.02)
    # one threshold and no minimum durations: the same noise cuts stick phases into pieces
    naive = stick_phases(t, w, enter_rad_s=0.2, leave_rad_s=0.2, min_stick_s=0.0, min_slip_s=0.0)
    assert naive.count > 2 * phases.count
    assert naive.mean_duration_s < 0.5 * phases.mean_duration_s


def test_a_short_excursion_joins_its_stick_phases_and_a_short_stick_is_not_one() -> None:
    t, w = _cycles([20.0] * 3)
    w = w.copy()
    w[round(7.0 * RATE_HZ)] = 1.0  # one sample moving inside the second stick phase
    phases = stick_phases(t, w, enter_rad_s=0.3)
    assert phases.count == 3
    w2 = np.full(t.size, 5.0)
    w2[100:102] = 0.0  # two samples near rest inside a slip
    assert stick_phases(t, w2, enter_rad_s=0.3).count == 0


def test_the_cycle_index_is_the_typical_cycle_not_the_hardest_one() -> None:
    t, w = _cycles([20.0, 20.0, 60.0, 20.0, 20.0, 20.0])
    phases = stick_phases(t, w, enter_rad_s=0.3)
    assert stick_slip_index_pct(w, 10.0) == pytest.approx(300.0, rel=1e-3)
    assert cycle_index_pct(t, w, phases, 10.0) == pytest.approx(100.0, rel=1e-3)
    steady = np.full(t.size, 10.0)
    assert cycle_index_pct(t, steady, stick_phases(t, steady, 0.3), 10.0) is None


def test_stick_phases_refuse_bad_thresholds_and_ragged_records() -> None:
    t, w = _cycles([20.0])
    with pytest.raises(TwinError, match="0 < enter <= leave"):
        stick_phases(t, w, enter_rad_s=0.5, leave_rad_s=0.2)
    with pytest.raises(TwinError, match="one time and one speed"):
        stick_phases(t[:-1], w, enter_rad_s=0.3)
