"""The foreign corpus: its parts, its truth in the library's terms, and one case built and
imported as a foreign log, read back."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from replay.codec import Decoder
from replay.mcaplog import read_log
from twin.cli import main
from twin.physics.model import build_effect
from twin.wavesim.corpus import PARTS, build, cases

RPM = math.pi / 30.0


def test_the_parts_are_apart_and_every_case_is_named_once() -> None:
    tuning, held_out = cases("tuning"), cases("held-out")
    assert {c.seed for c in tuning} == set(PARTS["tuning"])
    assert {c.seed for c in held_out} == set(PARTS["held-out"])
    names = [c.name for c in cases("all")]
    assert len(names) == len(set(names)) == len(tuning) + len(held_out)
    # a seed draws the operating point, so two seeds of one kind differ
    a, b = (c for c in tuning if c.name.startswith("field-wall-"))
    assert (a.srpm_rpm, a.wob_n, a.truth) != (b.srpm_rpm, b.wob_n, b.truth)


def test_the_truth_is_in_the_library_terms() -> None:
    # what a case hides is a registered effect with parameters the library accepts, so a
    # diagnosis can be scored against it
    hidden = [(name, params) for c in cases("all") for name, params in c.truth.items()]
    assert {n for n, _ in hidden} == {
        "stribeck",
        "bit_lobes",
        "formation_change",
        "borehole_friction",
        "mud_damping",
    }
    for name, params in hidden:
        build_effect(name, params)
    assert [c for c in cases("all") if not c.truth and "none" not in c.name] == []


def test_a_built_case_is_a_foreign_log_with_its_clocks(tmp_path: Path) -> None:
    (case,) = (c for c in cases("tuning") if c.name == "field-none-s1")
    duration = 30.0
    manifest = json.loads(build(tmp_path, [case], duration).read_text())
    (entry,) = manifest["cases"]
    assert entry["part"] == "tuning" and entry["hidden"] == {} and entry["duration_s"] == duration
    log = read_log(tmp_path / entry["log"])
    assert log.complete and not log.damage
    counts = log.counts()
    assert counts == entry["imported"]["written"]
    assert counts["surface"] == counts["truth"] == int(50 * duration) + 1
    assert not any(entry["imported"]["rejected"].values())
    dec = Decoder(clock_ns=None)
    msgs = {t: [dec.decode(m.topic, m.data) for m in log.of_topic(t)] for t in counts}
    surface = msgs["surface"]
    assert all(m.get("setpoint_rpm") is None for m in surface)  # no set point, as on a rig
    assert all(m.get("motor_torque_nm") is not None for m in surface)
    truth_t = np.array([m.t_ns for m in msgs["truth"]]) / 1e9
    truth_rpm = np.array([m["bit_rpm"] for m in msgs["truth"]])
    # the downhole stream is stamped by its own clock: against the truth it is off by the
    # acquisition's offset and drift, and matches within its noise once they are undone
    sensor = case.setup.acquisition(case.seed).downhole
    assert sensor is not None and sensor.offset_s > 0.1
    down_t = np.array([m.t_ns for m in msgs["downhole"]]) / 1e9
    down_rpm = np.array([m["rpm"] for m in msgs["downhole"]])
    late = down_t > 15.0
    aligned = np.interp(sensor.true_time_s(down_t[late]), truth_t, truth_rpm)
    naive = np.interp(down_t[late], truth_t, truth_rpm)
    err_aligned = np.sqrt(np.mean((down_rpm[late] - aligned) ** 2))
    err_naive = np.sqrt(np.mean((down_rpm[late] - naive) ** 2))
    assert err_aligned < 1.3  # the 1 rpm sensor noise
    assert err_naive > 3 * err_aligned


def test_the_command_lists_and_builds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["corpus", "list", "--part", "held-out", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert {e["part"] for e in listed} == {"held-out"} and len(listed) == len(cases("held-out"))
    assert (
        main(["corpus", "build", str(tmp_path), "--case", "field-mud-s0", "--duration", "5"]) == 0
    )
    assert (tmp_path / "field-mud-s0.mcap").is_file()
    assert main(["corpus", "build", str(tmp_path), "--case", "field-mud-s9"]) == 2
    assert "did you mean field-mud-s4" in capsys.readouterr().err


def test_a_lab_case_is_measured_as_the_lab_rig_measures(tmp_path: Path) -> None:
    # the PUC-Rio rig: 41 Hz for both ends, 1000-tick encoders, the motor torque and the
    # brake force, no shaft torque sensor
    (case,) = (c for c in cases("tuning") if c.name == "puc-none-s0")
    (entry,) = json.loads(build(tmp_path, [case], 5.0).read_text())["cases"]
    assert entry["rig"] == "puc-lab.yaml" and entry["base_model"] == "puc-lab-model.yaml"
    log = read_log(tmp_path / entry["log"])
    dec = Decoder(clock_ns=None)
    surface = [dec.decode("surface", m.data) for m in log.of_topic("surface")]
    downhole = [dec.decode("downhole", m.data) for m in log.of_topic("downhole")]
    assert len(surface) == len(downhole) == int(41 * 5.0) + 1
    tick_rpm = 60.0 / 1000 * 41.0
    speeds = np.array([m["rpm"] for m in surface] + [m["rpm"] for m in downhole])
    assert np.allclose(speeds / tick_rpm, np.round(speeds / tick_rpm), atol=1e-4)
    assert all(m["torque_nm"] is None and m["motor_torque_nm"] is not None for m in surface)
    assert all(m["torque_nm"] is None for m in downhole)
    assert np.mean([m["wob_n"] for m in downhole]) == pytest.approx(case.wob_n, abs=0.2)
