"""Sensors of the wave-equation generator: noise, quantization, spikes, dropouts, clocks."""

from __future__ import annotations

import numpy as np
import pytest

from twin.errors import WaveSimError
from twin.wavesim.sensors import Channel, Stream, first_order_lag

RNG = np.random.default_rng(5)


def test_noise_and_quantization_at_the_sample_rate() -> None:
    x = np.full(200_000, 3.0)
    y = Channel(noise_std=0.5).apply(x, 50.0, np.random.default_rng(1))
    assert np.std(y) == pytest.approx(0.5, rel=0.01) and np.mean(y) == pytest.approx(3.0, abs=0.01)
    q = Channel(noise_std=0.5, quantum=0.25).apply(x, 50.0, np.random.default_rng(1))
    assert np.allclose(q / 0.25, np.round(q / 0.25)) and len(np.unique(q)) > 5


def test_pair_spikes_keep_the_angle_and_single_spikes_do_not() -> None:
    x = np.linspace(0.0, 10.0, 50_000)
    pair = Channel(spike_rate_hz=1.0, spike_size=2.0).apply(x, 50.0, np.random.default_rng(2))
    # about one a second over 1000 s, two samples each (neighbours may share one)
    assert 1000 <= np.count_nonzero(np.abs(pair - x) > 1.0) <= 3000
    assert pair.sum() == pytest.approx(x.sum(), abs=1e-6)
    single = Channel(spike_rate_hz=1.0, spike_size=2.0, spike="single").apply(
        x, 50.0, np.random.default_rng(2)
    )
    hit = single != x
    assert 500 <= hit.sum() <= 1500 and np.allclose(np.abs(single[hit] - x[hit]), 2.0)


def test_dropouts_are_empty_samples() -> None:
    y = Channel(dropout=0.1).apply(np.zeros(100_000), 50.0, np.random.default_rng(3))
    assert np.isnan(y).mean() == pytest.approx(0.1, abs=0.005)


def test_a_stream_stamps_with_its_own_clock() -> None:
    t = np.arange(0.0, 20.0, 1e-3)
    stream = Stream(50.0, offset_s=0.3, drift_ppm=100.0)
    stamps, values = stream.sample(t, {"time": t})
    # the value is the true time at which the sensor's clock showed the stamp
    assert np.allclose(values["time"], (stamps - 0.3) / (1 + 1e-4))
    assert np.allclose(np.diff(stamps), 0.02) and stamps[0] >= 0.3
    assert values["time"][0] >= 0 and values["time"][-1] <= t[-1]


def test_an_averaging_stream_reports_interval_means() -> None:
    t = np.arange(0.0, 10.0, 1e-3)
    stamps, values = Stream(1.0, average=True).sample(t, {"x": np.sin(t)})
    expected = (np.cos(stamps - 1.0) - np.cos(stamps)) / 1.0
    assert np.allclose(values["x"], expected, atol=1e-3) and stamps[0] == 1.0


def test_the_hook_lag_is_first_order() -> None:
    t = np.arange(0.0, 5.0, 1e-3)
    y = first_order_lag(t, np.where(t > 0, 1.0, 0.0), 0.5)
    assert y[np.searchsorted(t, 0.5)] == pytest.approx(1 - np.exp(-1), abs=3e-3)
    assert first_order_lag(t, np.ones_like(t), 0.5) == pytest.approx(1.0)


def test_bad_sensor_settings_are_refused() -> None:
    with pytest.raises(WaveSimError, match="spike must be one of"):
        Channel(spike="burst")
    with pytest.raises(WaveSimError, match="dropout must lie"):
        Channel(dropout=1.0)
    with pytest.raises(WaveSimError, match="rate must be > 0"):
        Stream(0.0)
