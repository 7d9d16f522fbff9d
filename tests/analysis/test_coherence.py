"""How much of the stick-slip a surface speed carries: a top speed swung by the bit is
fully coherent with it at the stick-slip frequency, with the bit's lead; unrelated noise
is not. On the UFRJ lab log (where it is on the machine) the motor speed carries the
cycle's phase and lags the bit."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from replay.importers.ufrj import load_channels, spike_mask
from replay.repair import keep_integral
from twin.analysis.coherence import phase_carried
from twin.errors import TwinError

RATE_HZ = 200.0


def test_a_top_speed_swung_by_the_bit_carries_its_phase_and_lead() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 120.0, 1 / RATE_HZ)
    f = 1.5
    bit = 80.0 + 60.0 * np.sin(2 * np.pi * f * t) + rng.normal(0, 2.0, t.size)
    top = 80.0 + 30.0 * np.sin(2 * np.pi * f * t - np.radians(40.0)) + rng.normal(0, 2.0, t.size)
    got = phase_carried(RATE_HZ, top, bit, (0.5, 10.0))
    assert got.frequency_hz == pytest.approx(f, abs=0.05)
    assert got.coherence > 0.99
    assert got.gain == pytest.approx(2.0, rel=0.05)
    assert got.phase_deg == pytest.approx(40.0, abs=3.0)  # the bit leads by 40 degrees


def test_unrelated_speeds_are_not_coherent() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 120.0, 1 / RATE_HZ)
    bit = 80.0 + 60.0 * np.sin(2 * np.pi * 1.5 * t) + rng.normal(0, 2.0, t.size)
    top = 80.0 + rng.normal(0, 5.0, t.size)
    assert phase_carried(RATE_HZ, top, bit, (0.5, 10.0)).coherence < 0.2


def test_a_record_too_short_for_the_band_is_refused() -> None:
    with pytest.raises(TwinError, match="too short"):
        phase_carried(RATE_HZ, np.zeros(400), np.zeros(400), (0.5, 10.0))


def test_the_ufrj_motor_speed_carries_the_stick_slip_phase(
    ufrj_mat: Path, record_result: Callable[..., None]
) -> None:
    ch = load_channels(ufrj_mat)
    t = ch["t_s"]
    # the motor speed's glitches are not motion: repaired keeping the angle, as imported
    top = keep_integral(t, ch["top_rpm"], spike_mask(ch["top_rpm"], t))
    rate = 1.0 / float(np.median(np.diff(t)))
    got = phase_carried(rate, top, ch["bit_rpm"], (0.5, 20.0))
    record_result("ufrj_phase", **got.to_dict())
    assert 2.0 < got.frequency_hz < 3.5  # the log's stick-slip, about 2.7 Hz
    assert got.coherence > 0.95
    assert got.gain > 1.0  # the bit swings more than the motor ...
    assert got.phase_deg > 0.0  # ... and leads it: the string swings the motor
