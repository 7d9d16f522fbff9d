"""Stick-slip pieces: class thresholds with hysteresis, dominant frequency, map advice."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from twin.alerts import AlertError
from twin.alerts.rolling import Rolling
from twin.alerts.stickslip import (
    StickSlipSettings,
    advice,
    class_of,
    dominant_frequency_hz,
    load_map,
    next_class,
)
from twin.analysis.stability import StabilityMap

S = StickSlipSettings()


def test_classes_follow_the_documented_thresholds() -> None:
    assert [class_of(v, S) for v in (0, 24.9, 25, 49.9, 50, 99.9, 100, 300)] == [
        0,
        0,
        1,
        1,
        2,
        2,
        3,
        3,
    ]


def test_a_class_falls_only_hysteresis_below_its_threshold() -> None:
    assert next_class(45.0, 2, S) == 2  # 50 - 10 < 45: stays moderate
    assert next_class(39.0, 2, S) == 1
    assert next_class(10.0, 3, S) == 0
    assert next_class(95.0, 3, S) == 3
    assert next_class(60.0, 1, S) == 2  # up at once


@pytest.mark.parametrize("f_true", [0.1, 1.18, 3.0])
def test_dominant_frequency_of_a_noisy_stick_slip_like_signal(f_true: float) -> None:
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, 60, 3000))
    omega = (
        5.0 + np.clip(6.0 * np.sin(2 * np.pi * f_true * t), -5, None) + rng.normal(0, 0.2, t.size)
    )
    f = dominant_frequency_hz(t, omega, (0.03, 5.0), 0.5)
    assert f == pytest.approx(f_true, rel=0.03)


def test_noise_alone_has_no_dominant_frequency() -> None:
    rng = np.random.default_rng(2)
    t = np.linspace(0, 60, 3000)
    assert dominant_frequency_hz(t, 5.0 + rng.normal(0, 0.05, t.size), (0.03, 5.0), 0.5) is None


def test_rolling_window_keeps_rows_in_time_and_drops_old_chunks() -> None:
    r = Rolling(1)
    for i in range(100):
        r = r.push(i * 0.1, float(i))
        if i % 10 == 9:
            r = r.seal(i * 0.1 - 3.0)
    rows = r.since(7.0)
    assert rows[0, 0] == pytest.approx(7.0) and rows[-1, 1] == 99.0
    assert r.since(0.0)[0, 0] >= 5.9  # chunks ending before 6.9 - 1 s were dropped


def _map() -> StabilityMap:
    # rows = WOB (100, 200, 300 kN), columns = SRPM (60, 90, 120, 150)
    ss = [[80.0, 10.0, 5.0, 0.0], [120.0, 90.0, 20.0, 5.0], [150.0, 130.0, 110.0, 30.0]]
    return StabilityMap(
        [60.0, 90.0, 120.0, 150.0], [100e3, 200e3, 300e3], ss, "rest", 60.0, 20.0, {}, {}
    )


def test_advice_names_the_nearest_stable_rpm_and_wob() -> None:
    adv = advice(_map(), 90.0, 200e3)
    assert [(a["action"], a["srpm_rpm"], a["wob_n"]) for a in adv] == [
        ("raise_rpm", 120.0, 200e3),
        ("lower_wob", 90.0, 100e3),
    ]
    assert all(a["ss_pct"] < 25 for a in adv)
    # at 300 kN nothing is stable along the row or column except moving elsewhere
    far = advice(_map(), 60.0, 300e3)
    assert far and all(a["ss_pct"] < 25 for a in far)


def test_map_file_is_checked(tmp_path: Path) -> None:
    good = tmp_path / "map.json"
    m = _map()
    good.write_text(json.dumps({"srpm_rpm": m.srpm_rpm, "wob_n": m.wob_n, "ss_pct": m.ss_pct}))
    assert load_map(good).value(120.0, 200e3) == 20.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"srpm_rpm": [1, 2], "wob_n": [1], "ss_pct": [[1]]}))
    with pytest.raises(AlertError, match=r"bad\.json: ss_pct must have 1 rows"):
        load_map(bad)
    with pytest.raises(AlertError, match=r"missing\.json: cannot read"):
        load_map(tmp_path / "missing.json")


def test_settings_are_checked() -> None:
    with pytest.raises(AlertError, match="convention"):
        StickSlipSettings(convention="max")
    with pytest.raises(AlertError, match="thresholds must increase"):
        StickSlipSettings(mild_pct=60.0)
