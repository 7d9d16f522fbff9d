"""A sensor's noise read off its record: white noise on a stick-slip trace with sharp
breakaways, and an encoder's rounding on a steady one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from replay import ReplayError
from replay.noise import resolution, white_noise_std


def _stick_slip(t_s: np.ndarray) -> np.ndarray:
    """At rest for 3 s of each 8 s cycle; the bit breaks away to 250 rpm in 0.1 s and
    slows down over the rest of the cycle."""
    slip = np.clip(np.mod(t_s, 8.0) - 3.0, 0.0, None)
    return 250.0 * np.minimum(slip / 0.1, 1.0) * (1.0 - slip / 5.0)


def test_white_noise_under_sharp_breakaways_is_measured_to_a_few_per_cent() -> None:
    t = np.arange(0.0, 120.0, 0.02)
    x = _stick_slip(t) + np.random.default_rng(1).normal(0.0, 1.0, t.size)
    assert white_noise_std(x) == pytest.approx(1.0, rel=0.05)
    # the plain std of the differences takes the breakaways for noise
    assert np.std(np.diff(x, 2)) / math.sqrt(6.0) > 1.5


def test_rounding_to_an_encoder_tick_counts_as_noise() -> None:
    tick = 2.46
    t = np.arange(0.0, 60.0, 0.0244)
    x = np.round((55.0 + 3.0 * np.sin(t)) / tick) * tick
    assert resolution(x) == pytest.approx(tick)
    assert white_noise_std(x) == pytest.approx(tick / math.sqrt(12.0), rel=0.2)
    assert resolution(x + np.random.default_rng(2).normal(0.0, 0.1, x.size)) == 0.0


def test_too_few_readings_are_refused_with_the_channel_named() -> None:
    with pytest.raises(ReplayError, match=r"surface\.rpm: 5 readings"):
        white_noise_std(np.zeros(5), "surface.rpm")
