"""Sensor models and the lab/field log generator."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from replay.channels import BIT_SPEED, DOWNHOLE_TORQUE, SURFACE_WOB
from replay.codec import Decoder, Message
from replay.mcaplog import Log, read_log
from twin.cli import main
from twin.data import model_path, rig_path
from twin.errors import ConfigError, GeneratorError
from twin.generator import GenerateSettings, generate, parse_effect, write_simulation
from twin.generator.scenarios import SCENARIOS
from twin.generator.sensors import (
    Channel,
    StreamSpec,
    box_average,
    encoder_speed,
    kept_after_dropouts,
    sample_times,
    stamps_ns,
)
from twin.physics.model import load_model, parse_model
from twin.rig import load_rig, parse_rig
from twin.sim.simulator import Drive, simulate

RPM = 2 * math.pi / 60


def _fields(log: Log, topic: str) -> list[dict]:
    return [json.loads(m.data) for m in log.of_topic(topic)]


def test_box_average_is_the_mean_over_the_period() -> None:
    t = np.linspace(0.0, 10.0, 10001)
    x = 3.0 * t + np.sin(2 * np.pi * 50.0 * t)  # a ramp plus a 50 Hz tone
    at = np.array([1.0, 2.0, 5.5])
    # Averaging over whole periods of the tone removes it (anti-alias) and keeps the ramp.
    assert np.allclose(box_average(t, x, at, 0.02), 3.0 * (at - 0.01), atol=1e-4)


def test_encoder_speed_is_quantized_to_one_count_per_period() -> None:
    t = np.linspace(0.0, 2.0, 20001)
    phi = 5.0 * t  # 5 rad/s
    at = np.arange(1, 101) * 0.02
    speed = encoder_speed(t, phi, at, ticks=1000, first_period_s=0.02)
    quantum = 2 * math.pi / 1000 / 0.02
    assert np.allclose(speed / quantum, np.round(speed / quantum))
    assert abs(speed.mean() - 5.0) < quantum / 10
    assert set(np.round(speed / quantum).astype(int)) <= {15, 16}


def test_a_sensor_sees_only_what_its_signal_may() -> None:
    assert Channel(DOWNHOLE_TORQUE, sees="tob_nm").source == "tob_nm"
    assert Channel(BIT_SPEED, encoder_ticks=1000).source == "phi_bit_rad"
    with pytest.raises(GeneratorError, match=r"downhole\.torque_nm cannot see 'wob_n'"):
        Channel(DOWNHOLE_TORQUE, sees="wob_n")
    with pytest.raises(GeneratorError, match="not a speed"):
        Channel(SURFACE_WOB, encoder_ticks=1000)
    with pytest.raises(GeneratorError, match=r"downhole\.rpm is another stream's"):
        StreamSpec("surface", 10.0, (Channel(BIT_SPEED),))


def test_irregular_daq_jitter_dropouts_and_clock() -> None:
    rng = np.random.default_rng(1)
    spec = StreamSpec("downhole", 40.0, (Channel(BIT_SPEED),), interval_spread=0.06)
    t = sample_times(spec, 100.0, rng)
    dt = np.diff(t)
    assert np.all(dt >= 0.94 / 40 - 1e-12) and np.all(dt <= 1.06 / 40 + 1e-12)
    assert dt.std() > 0.01 / 40
    jit = StreamSpec("surface", 10.0, (), jitter_s=0.002)
    tj = sample_times(jit, 100.0, rng)
    assert np.all(np.diff(tj) > 0) and 0.001 < np.std(tj - np.round(tj * 10) / 10) < 0.003
    drop = StreamSpec("downhole", 50.0, (), dropout_per_s=0.1, dropout_mean_s=2.0)
    td = sample_times(drop, 200.0, rng)
    keep = kept_after_dropouts(td, drop, 200.0, rng)
    assert 0.5 < keep.mean() < 0.95  # about 20 % expected out
    clock = StreamSpec("downhole", 50.0, (), clock_offset_s=0.35, clock_drift_ppm=100.0)
    stamps = stamps_ns(clock, np.array([0.0, 100.0]), 1000)
    assert stamps.tolist() == [1000 + 350_000_000, 1000 + 100_350_000_000 + 10_000_000]


def test_effect_option_parsing() -> None:
    assert parse_effect("stribeck") == ("stribeck", {})
    assert parse_effect("bit_lobes:n=3,a=0.15") == ("bit_lobes", {"n": 3, "a": 0.15})
    with pytest.raises(GeneratorError, match="not k=v"):
        parse_effect("bit_lobes:n")
    with pytest.raises(GeneratorError, match="not a number"):
        parse_effect("bit_lobes:n=three")


def test_scenario_rigs_and_models_ship_and_load() -> None:
    assert set(SCENARIOS) >= {"field", "snl-lab", "puc-lab", "aberdeen-lab"}
    for sc in SCENARIOS.values():
        chain = load_rig(rig_path(sc.rig))
        assert chain.name == sc.rig
        load_model(model_path(sc.model))
    snl = load_rig(rig_path("snl-lab"))
    assert snl.inertia_kg_m2[-1] == 0.0536 and snl.stiffness_nm_rad[0] == 58962.0  # Table 3.12
    abd = load_rig(rig_path("aberdeen-lab"))
    assert abd.inertia_kg_m2[1:].tolist() == [5.382e-3, 18.9e-3]  # Table 6.1
    assert abd.stiffness_nm_rad.tolist() == [5.22, 2.51]  # Table 6.2


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_writes_a_valid_log(name: str, tmp_path: Path) -> None:
    out = tmp_path / f"{name}.mcap"
    duration = 12.0
    report = generate(GenerateSettings(name, duration_s=duration, seed=3), out)
    log = read_log(out)
    assert log.complete and report.counts == log.counts()
    assert set(log.counts()) == {"surface", "downhole", "truth"}
    dec = Decoder(clock_ns=None)
    for m in log.messages:
        assert isinstance(dec.decode(m.topic, m.data), Message)
        assert m.log_time_ns == json.loads(m.data)["t_ns"]
    assert [m.log_time_ns for m in log.messages] == sorted(m.log_time_ns for m in log.messages)
    # Metadata: the rig builds, the scenario names its source and holds the truth model.
    assert parse_rig(log.metadata["rig"]["text"]).name == SCENARIOS[name].rig
    settings = yaml.safe_load(log.metadata["scenario"]["settings"])
    assert (
        settings["scenario"] == name and settings["seed"] == 3 and "seed 00" in settings["source"]
    )
    assert parse_model(log.metadata["scenario"]["truth_model"]).name == SCENARIOS[name].model
    rate = SCENARIOS[name].surface.rate_hz
    assert 0.7 * rate * duration <= log.counts()["surface"] <= 1.1 * rate * duration


def test_field_log_has_offset_downhole_clock_noise_and_dropouts(tmp_path: Path) -> None:
    out = tmp_path / "field.mcap"
    generate(GenerateSettings("field", duration_s=60.0, seed=11), out)
    log = read_log(out)
    truth = _fields(log, "truth")
    t_true = np.array([m["t_ns"] for m in truth]) / 1e9
    bit = np.array([m["bit_rpm"] for m in truth])
    down = _fields(log, "downhole")
    t_dh = np.array([m["t_ns"] for m in down]) / 1e9
    rpm = np.array([m["rpm"] for m in down])

    def misfit(offset_s: float) -> float:
        return float(np.sqrt(np.mean((np.interp(t_dh - offset_s, t_true, bit) - rpm) ** 2)))

    # The downhole clock runs 0.35 s ahead of the true (surface) clock.
    assert misfit(0.35) < 0.5 * misfit(0.0)
    assert 0.5 < misfit(0.35) < 15.0  # noise and averaging are there, but small
    assert np.max(np.diff(t_dh)) > 0.1  # telemetry dropouts leave gaps of several samples
    assert len(down) < 60 * 50
    surf = _fields(log, "surface")
    assert {m["setpoint_rpm"] for m in surf if m["t_ns"] / 1e9 - t_true[0] > 15} == {120.0}
    wob = [m["wob_n"] for m in surf]
    assert 185e3 < np.median(wob[: len(wob) // 3]) < 197e3  # seed 000 sample 1: 191 kN
    assert 239e3 < np.median(wob[-len(wob) // 3 :]) < 251e3  # sample 2: 245 kN
    assert all(m["bit_depth_m"] > 5200.0 for m in surf)


def test_encoder_rig_speeds_come_in_counts(tmp_path: Path) -> None:
    out = tmp_path / "abd.mcap"
    generate(GenerateSettings("aberdeen-lab", duration_s=10.0), out)
    log = read_log(out)
    quantum_rpm = (2 * math.pi / 4000 * 100.0) / RPM
    for topic in ("surface", "downhole"):
        counts = np.array([m["rpm"] for m in _fields(log, topic)]) / quantum_rpm
        assert np.allclose(counts, np.round(counts), atol=1e-4)
    # One DAQ: both streams share their sample instants.
    assert [m["t_ns"] for m in _fields(log, "surface")] == [
        m["t_ns"] for m in _fields(log, "downhole")
    ]


def test_rates_seed_and_effects_options(tmp_path: Path) -> None:
    a, b, c = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "c.mcap"
    settings = GenerateSettings(
        "field",
        duration_s=10.0,
        seed=5,
        surface_hz=20.0,
        downhole_hz=25.0,
        effects=(("bit_lobes", {"n": 3, "a": 0.15}), ("sensor_delay", {"delay_s": 0.1})),
    )
    generate(settings, a)
    generate(settings, b)
    generate(GenerateSettings("field", duration_s=10.0, seed=6, surface_hz=20.0), c)
    la, lb, lc = read_log(a), read_log(b), read_log(c)
    assert [m.data for m in la.messages] == [m.data for m in lb.messages]  # reproducible
    assert [m.data for m in la.of_topic("surface")] != [m.data for m in lc.of_topic("surface")]
    assert 150 <= la.counts()["surface"] <= 200 and 200 <= la.counts()["downhole"] <= 250
    effects = {tuple(m["effects"]) for m in _fields(la, "truth")}
    assert effects == {("bit_lobes", "sensor_delay")}
    truth_model = parse_model(la.metadata["scenario"]["truth_model"])
    assert truth_model.effect_names() == ["bit_lobes", "sensor_delay"]
    with pytest.raises(ConfigError, match="unknown effect 'nope'"):
        generate(GenerateSettings("field", duration_s=5.0, effects=(("nope", {}),)), c)


def test_generate_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli.mcap"
    rc = main(
        [
            "generate",
            "puc-lab",
            "--out",
            str(out),
            "--duration",
            "8",
            "--seed",
            "2",
            "--effect",
            "stribeck",
        ]
    )
    assert rc == 0
    assert "wrote" in capsys.readouterr().out
    assert read_log(out).counts()["surface"] > 250
    assert main(["generate", "field", "--out", str(out), "--effect", "stribeck:x=1"]) == 2
    assert "unknown parameter" in capsys.readouterr().err


def test_write_simulation_logs_a_run_with_ideal_sensors(tmp_path: Path) -> None:
    chain = load_rig(rig_path("puc-lab"))
    model = load_model(model_path("puc-lab-model"))
    res = simulate(chain, model, Drive.constant(55.0, 50.0, ramp_s=0.1), duration_s=5.0, dt_s=0.001)
    counts = write_simulation(tmp_path / "sim.mcap", chain, model, res)
    log = read_log(tmp_path / "sim.mcap")
    assert counts == log.counts() and counts["downhole"] == 500
    truth = _fields(log, "truth")
    down = _fields(log, "downhole")
    assert (
        max(abs(d["rpm"] - t["bit_rpm"]) for d, t in zip(down[10:], truth[10:], strict=False)) < 30
    )
    assert parse_rig(log.metadata["rig"]["text"]).name == "puc-lab"
