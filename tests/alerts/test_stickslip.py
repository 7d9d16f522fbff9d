"""Stick-slip pieces: class thresholds with hysteresis, dominant frequency, map advice."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from twin.alerts import AlertError
from twin.alerts.rolling import BLOCK_ROWS, Rolling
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


def test_rolling_window_gives_the_rows_since_a_time_and_drops_old_blocks() -> None:
    r, rows = Rolling(1), []
    keep_s = 3.0
    for i in range(3000):
        t = i * 0.01
        r = r.push(t, float(i))
        rows.append((t, float(i)))
        if i % 10 == 9:
            r = r.seal(t - keep_s)
            held = sum(c.shape[0] for c in r.chunks)
            # the window plus at most one block begun before it (a block grows to
            # BLOCK_ROWS - 1 + one seal's 10 rows)
            assert held <= keep_s / 0.01 + 1 + BLOCK_ROWS + 9
            assert len(r.chunks) <= math.ceil(held / BLOCK_ROWS) + 1
        if i % 7 == 0 and t > keep_s:  # pending rows included; times as pushed
            t_min = t - keep_s * (i % 5) / 4
            want = np.array([row for row in rows if row[0] >= t_min])
            np.testing.assert_array_equal(r.since(t_min), want)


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
