"""Compare and where-it-fails on generated logs: metrics per channel, the truth model
against a model without the hidden effect, noise levels, failure windows and regimes."""

from __future__ import annotations

import numpy as np
import pytest

from twin.data import model_path
from twin.diagnose import DiagnosisError
from twin.diagnose.compare import metrics, predict, step_for
from twin.diagnose.data import load_measured, noise_std
from twin.diagnose.regimes import REGIMES, where_it_fails
from twin.diagnose.windows import Windows, parse_window
from twin.physics.model import load_model, parse_model


def test_noise_level_of_white_noise_on_a_smooth_signal() -> None:
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 20.0, 4000)
    y = 3.0 * np.sin(2 * np.pi * 0.5 * t) + rng.normal(0.0, 0.2, t.size)
    assert noise_std(y) == pytest.approx(0.2, rel=0.1)


def test_truth_model_matches_and_the_base_model_fails_where_the_effect_acts(generated) -> None:
    path = generated("aberdeen-lab", "formation_change", {"t": 20.0, "mu_scale": 1.3}, 2)
    meas = load_measured(path)
    assert meas.truth_model_yaml and meas.rig is not None
    truth = parse_model(meas.truth_model_yaml)
    base = load_model(model_path("aberdeen-lab-model"))
    dt = step_for(meas)
    t0, t1 = 0.0, meas.t_end_s
    m_truth = metrics(meas, predict(meas.rig, truth, meas, dt), t0, t1)
    pred_base = predict(meas.rig, base, meas, dt)
    m_base = metrics(meas, pred_base, t0, t1)
    for key in (
        "rmse",
        "max_error",
        "nrmse",
        "noise_std",
        "dominant_hz_measured",
        "dominant_hz_model",
        "psd_mismatch_db",
    ):
        assert key in m_base["channels"]["tob_nm"]
    for key in (
        "ss_pct_measured",
        "ss_pct_model",
        "stick_fraction_measured",
        "stick_fraction_model",
        "mean_stick_s_measured",
        "loop_overlap",
    ):
        assert key in m_base["overall"]
    for ch in ("omega_bit_rad_s", "tob_nm"):
        assert m_truth["channels"][ch]["rmse"] < 0.4 * m_base["channels"][ch]["rmse"]
    found = where_it_fails(meas, base, pred_base, t0, t1)
    failures = found["failures"]
    assert failures and sum(f["share_of_error"] for f in failures) <= 1.0 + 1e-9
    assert all(f["regime"] in (*REGIMES, "any") for f in failures)
    # the harder rock acts from t = 20 s: that is where the error is
    after = sum(f["share_of_error"] for f in failures if f["t_start"] >= 19.0)
    assert after > 0.5 * sum(f["share_of_error"] for f in failures)
    shares = {r["regime"]: r for r in found["regimes"]}
    assert (
        shares["after_formation_change"]["share_of_error"]
        > shares["after_formation_change"]["share_of_time"]
    )


def test_windows_interleave_and_bad_windows_are_refused() -> None:
    w = Windows(0.0, 40.0)
    t = np.linspace(0.0, 40.0, 401)
    assert not np.any(w.fit(t) & w.validation(t))
    assert w.fit(t).sum() + w.validation(t).sum() == t.size
    assert parse_window("10:", 0.0, 59.0) == (10.0, 59.0)
    with pytest.raises(DiagnosisError, match="S:E"):
        parse_window("10", 0.0, 59.0)
    beyond = r"beyond the readable data of the log, t = 0 \.\. 59 s"
    with pytest.raises(DiagnosisError, match=beyond):
        parse_window("70:80", 0.0, 59.0)
