"""Estimation accuracy, consistency, outages, reorder window and re-initialization on
generated logs with truth."""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from replay import codec
from replay.channels import UnknownSignalError
from replay.mcaplog import read_log
from twin.data import model_path, rig_path
from twin.estimate.config import MEASURED_SIGNALS, FilterConfig
from twin.estimate.estimator import Estimator, build_filter
from twin.estimate.offline import config_for_log, run_log, score
from twin.generator import GenerateSettings, generate
from twin.physics.model import build_effect, load_model
from twin.rig import load_rig

MODEL = load_model(model_path("field-model1"))


@pytest.fixture(scope="module")
def field(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("est") / "field.mcap"
    generate(GenerateSettings("field", duration_s=120.0, seed=1, surface_hz=50.0), out)
    return out


def _score(path: Path, model: object = MODEL, **cfg: object) -> tuple[dict, object]:
    log = read_log(path)
    config = config_for_log(log, FilterConfig(**cfg))  # type: ignore[arg-type]
    run = run_log(log, model, config)  # type: ignore[arg-type]
    return score(run, log, config), run


def _seeds(ci: int) -> list[object]:
    """Seeds 1-3 of an acceptance run: ``ci`` runs in CI, the others are ``slow``."""
    return [s if s == ci else pytest.param(s, marks=pytest.mark.slow) for s in (1, 2, 3)]


def _consistent(block: dict) -> bool:
    return 0.85 <= block["coverage_2sigma"] <= 0.99


# The acceptance targets on 120 s logs in full stick-slip at 50 Hz surface, with the model
# that generated the log (puc-lab: its surface stream has no WOB, the rig's 30 N is set).
@pytest.mark.parametrize("seed", _seeds(1))
@pytest.mark.parametrize(
    "scenario,model,wob_n", [("field", "field-model1", None), ("puc-lab", "puc-lab-model", 30.0)]
)
def test_targets_surface_only_and_fused(
    tmp_path: Path,
    record_result: Callable[..., None],
    scenario: str,
    model: str,
    wob_n: float | None,
    seed: int,
) -> None:
    path = tmp_path / f"{scenario}-{seed}.mcap"
    generate(GenerateSettings(scenario, duration_s=120.0, seed=seed, surface_hz=50.0), path)
    m = load_model(model_path(model))
    s, _ = _score(path, m, use_downhole=False, wob_default_n=wob_n)
    rt, sm = s["realtime"]["all"], s["smoothed"]["all"]
    assert set(s["realtime"]) == {"all", "surface-only"}
    assert rt["bit_rpm_rmse_pct_of_srpm"] <= 10.0, rt
    assert sm["bit_rpm_rmse_pct_of_srpm"] <= 4.0, sm
    assert _consistent(rt) and _consistent(sm), (rt, sm)
    fused, _ = _score(path, m, wob_default_n=wob_n)
    assert fused["realtime"]["fused"]["bit_rpm_rmse_pct_of_srpm"] <= 2.0, fused["realtime"]
    record_result(
        "estimate_targets",
        log=scenario,
        seed=seed,
        realtime=rt,
        smoothed=sm,
        fused=fused["realtime"]["fused"],
    )


@pytest.mark.parametrize("seed", _seeds(1))
def test_a_missing_effect_shows_and_adding_it_brings_the_estimate_back(
    tmp_path: Path, record_result: Callable[..., None], seed: int
) -> None:
    # truth with Stribeck velocity weakening (the effect's defaults); the base model lacks it
    path = tmp_path / "stribeck.mcap"
    generate(
        GenerateSettings(
            "field", duration_s=120.0, seed=seed, surface_hz=50.0, effects=(("stribeck", {}),)
        ),
        path,
    )
    assert "stribeck" in read_log(path).metadata["scenario"]["truth_model"]
    with_effect = replace(MODEL, name="with-stribeck").with_effect(build_effect("stribeck", {}))
    base, _ = _score(path, MODEL, use_downhole=False)
    fixed, _ = _score(path, with_effect, use_downhole=False)
    for block in ("realtime", "smoothed"):
        worse, better = base[block]["all"], fixed[block]["all"]
        assert worse["bit_rpm_rmse_pct_of_srpm"] > better["bit_rpm_rmse_pct_of_srpm"] + 2.0
    assert base["realtime"]["all"]["bit_rpm_rmse_pct_of_srpm"] > 15.0
    assert fixed["realtime"]["all"]["bit_rpm_rmse_pct_of_srpm"] <= 10.0
    assert _consistent(fixed["realtime"]["all"])
    # the sharper breakaway excites the modes the 400 m lumping gets wrong: the smoothed
    # target needs the finer 260 m lumping
    fine, _ = _score(path, with_effect, use_downhole=False, element_length_m=260.0)
    rt, sm = fine["realtime"]["all"], fine["smoothed"]["all"]
    assert rt["bit_rpm_rmse_pct_of_srpm"] <= 10.0 and sm["bit_rpm_rmse_pct_of_srpm"] <= 4.0
    assert _consistent(rt) and _consistent(sm), (rt, sm)
    rows = {"field-model1, 400 m": base, "+ stribeck, 400 m": fixed, "+ stribeck, 260 m": fine}
    for row, s in rows.items():
        record_result(
            "estimate_missing_effect",
            model=row,
            seed=seed,
            realtime=s["realtime"]["all"],
            smoothed=s["smoothed"]["all"],
        )


def test_fused_with_downhole_and_outages_switch_without_jump(field: Path) -> None:
    s, run = _score(field)
    assert _consistent(s["realtime"]["all"]), s["realtime"]["all"]
    est = run.estimates
    modes = [e.mode for e in est]
    assert "surface-only" in modes and "fused" in modes  # the log has downhole outages
    rpm = np.array([e.bit_rpm for e in est])
    std = np.array([e.bit_rpm_std for e in est])
    jumps = np.abs(np.diff(rpm))
    switch = np.array([a != b for a, b in itertools.pairwise(modes)])
    # at a switch the estimate moves at most by what its stated uncertainty allows
    assert np.all(jumps[switch] <= 3.0 * std[:-1][switch] + np.percentile(jumps, 99))
    m = np.array(modes)
    assert np.median(std[m == "surface-only"]) > 2 * np.median(std[m == "fused"])


def _messages(path: Path) -> list[codec.Message]:
    log = read_log(path)
    dec = codec.Decoder(clock_ns=None)
    out = []
    for m in log.in_time_order():
        if m.topic in ("surface", "downhole"):
            msg = dec.decode(m.topic, m.data)
            assert isinstance(msg, codec.Message)
            out.append(msg)
    return out


def _estimator(path: Path, **cfg: object) -> Estimator:
    log = read_log(path)
    config = config_for_log(log, FilterConfig(**cfg))  # type: ignore[arg-type]
    return Estimator(load_rig(rig_path("field-5200m")), MODEL, config)


def test_reorder_window_restores_order_and_drops_stale(field: Path) -> None:
    # in log order the downhole samples already come 0.35 s late (the tool's clock runs
    # ahead); delayed by a few more samples (still inside the window) nothing may change
    msgs = _messages(field)[:1500]
    a = _estimator(field)
    assert a.config.downhole_clock_offset_s > 0
    late = [i + 0.5 + 6 * (m.topic == "downhole" and i >= 300) for i, m in enumerate(msgs)]
    delayed = [m for _, m in sorted(zip(late, msgs, strict=True), key=lambda p: p[0])]
    assert delayed != msgs
    b = _estimator(field)
    out_a = [e for m in msgs for e in a.push(m).estimates] + list(a.finish().estimates)
    out_b = [e for m in delayed for e in b.push(m).estimates] + list(b.finish().estimates)
    assert [e.t_ns for e in out_a] == [e.t_ns for e in out_b]
    assert [e.bit_rpm for e in out_a] == [e.bit_rpm for e in out_b]
    assert a.counters["stale_downhole"] == b.counters["stale_downhole"]
    assert "fused" in {e.mode for e in out_a}
    msgs = [m for m in msgs if m.topic == "surface"]
    # a sample older than the filter's time is stale: counted, the filter goes on
    c = _estimator(field, use_downhole=False)
    for m in msgs[:300]:
        c.push(m)
    late = c.push(msgs[10])
    assert "stale_surface" in late.events and c.counters["stale_surface"] == 1
    assert c.push(msgs[300]).estimates or c.push(msgs[301]).estimates


def test_divergence_reinitializes_and_reports(field: Path) -> None:
    msgs = [m for m in _messages(field) if m.topic == "surface"][:1500]
    est = _estimator(field, use_downhole=False, nis_window=50)
    bad = []
    for i, m in enumerate(msgs):
        if 800 <= i < 1100:  # a torque sensor gone wrong: +60 kN·m
            fields = dict(m.fields)
            fields["torque_nm"] = fields["torque_nm"] + 6e4
            m = codec.Message(m.topic, m.t_ns, fields)
        bad += est.push(m).estimates
    assert est.counters["reinit"] >= 1
    assert any(e.reinitialized for e in bad)
    assert all(np.isfinite([e.bit_rpm, e.bit_rpm_std, e.tob_nm, e.tob_nm_std]).all() for e in bad)
    assert np.all(np.isfinite(est.state.ekf.p))


@pytest.mark.parametrize("seed", _seeds(2))
def test_wits_rate_stays_consistent_and_says_it_cannot_resolve(
    tmp_path: Path, record_result: Callable[..., None], seed: int
) -> None:
    path = tmp_path / "wits.mcap"
    generate(GenerateSettings("field", duration_s=120.0, seed=seed, surface_hz=1.0), path)
    s, run = _score(path, use_downhole=False)
    assert s["stick_slip_resolved"] is False
    assert not run.estimates[-1].resolved
    # both stay consistent (about 110 samples): neither claims to know where in its
    # cycle the bit is
    for block in (s["realtime"]["all"], s["smoothed"]["all"]):
        assert _consistent(block), block
    record_result(
        "estimate_wits",
        seed=seed,
        samples=read_log(path).counts()["surface"],
        realtime=s["realtime"]["all"],
        smoothed=s["smoothed"]["all"],
    )


def test_cli_estimate_scores_and_writes(field: Path, tmp_path: Path, twin) -> None:
    out = tmp_path / "est.mcap"
    model = str(model_path("field-model1"))
    proc = twin(
        "estimate", str(field), "--model", model, "--out", str(out), "--no-downhole", "--score",
        timeout_s=120,
    )  # fmt: skip
    scores = json.loads(proc.stdout)
    for key in ("bit_rpm_rmse", "bit_rpm_rmse_pct_of_srpm", "tob_rmse", "coverage_2sigma"):
        assert key in scores["realtime"]["surface-only"]
    log = read_log(out)
    counts = log.counts()
    assert counts["bit_state"] == read_log(field).counts()["surface"]
    assert counts["bit_state_smoothed"] == counts["bit_state"]
    for m in log.of_topic("bit_state")[:50]:
        assert isinstance(codec.parse("bit_state", m.data), codec.Message)


def test_model_reload_keeps_the_state(field: Path) -> None:
    msgs = _messages(field)[:600]
    est = _estimator(field)
    for m in msgs:
        est.push(m)
    before = est.state.ekf.xa.copy()
    stribeck = replace(MODEL, name="with-stribeck").with_effect(build_effect("stribeck", {}))
    assert est.reload(stribeck)
    assert np.array_equal(est.state.ekf.xa, before)
    assert est.model.effect_names() == ["stribeck"]


def test_noise_is_keyed_by_wire_field_and_an_unknown_key_is_refused(field: Path) -> None:
    msgs = _messages(field)[:600]

    def bit_rpm(**cfg: object) -> list[float]:
        est = _estimator(field, **cfg)
        return [e.bit_rpm for m in msgs for e in est.push(m).estimates]

    # a very noisy torque sensor is all but ignored: the estimate changes
    noisy = bit_rpm(noise={"surface.torque_nm": 5e4})
    assert noisy != bit_rpm()
    # the model channel's name means the same sensor
    assert noisy == bit_rpm(noise={"surface_torque": 5e4})
    with pytest.raises(UnknownSignalError, match=r"'surface\.rmp'.*surface\.rpm"):
        FilterConfig(noise={"surface.rmp": 1.0})
    with pytest.raises(UnknownSignalError, match=r"'surface\.wob_n'"):
        FilterConfig(noise={"surface.wob_n": 1.0})  # not a channel the filter measures


def test_the_models_channels_are_the_tables() -> None:
    # the PI top drive of the PUC rig has every channel, the motor torque too
    rig, model = load_rig(rig_path("puc-lab")), load_model(model_path("puc-lab-model"))
    proc = build_filter(rig, model, FilterConfig()).process
    assert set(proc.channels) == {s.channel for s in MEASURED_SIGNALS}


def _shifted(msgs: list[codec.Message], offset_s: float) -> list[codec.Message]:
    return [codec.Message(m.topic, m.t_ns + round(offset_s * 1e9), m.fields) for m in msgs]


@pytest.mark.parametrize("offset_s", [1e6, -1e4], ids=["forward", "back"])
def test_a_gap_or_a_step_back_of_the_clock_is_a_restart_not_a_walk(
    field: Path, offset_s: float
) -> None:
    # 1e6 s of 10 ms grid steps would be 1e8 steps: only a restart finishes at once
    msgs = _messages(field)
    before, after = msgs[:1500], _shifted(msgs[1500:3000], offset_s)
    est = _estimator(field)
    assert 10.0 <= est.filter.gap_s < 60.0  # a few stick-slip periods of the field string
    out = [s for m in before + after for s in [est.push(m)]] + [est.finish()]
    gaps = [g for s in out for g in s.gaps]
    assert len(gaps) == 1 and est.counters["gaps"] == 1 and est.gaps == tuple(gaps)
    assert gaps[0].duration_s == pytest.approx(offset_s, abs=1.0)
    assert gaps[0].to_ns == next(m.t_ns for m in after if m.topic == "surface")
    stamps = {m.t_ns for m in after if m.topic == "surface"}
    resumed = [e for s in out for e in s.estimates if e.t_ns in stamps]
    assert resumed[0].reinitialized and len(resumed) > 0.9 * len(stamps)
    assert all(np.isfinite([e.bit_rpm, e.bit_rpm_std]).all() for e in resumed)
    assert any(e.t_ns in stamps for s in out for e in s.smoothed)
    assert est.counters["stale_surface"] == 0
