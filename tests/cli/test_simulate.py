"""``twin simulate``: the command a user runs first, end to end in a subprocess."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from replay.mcaplog import read_log
from twin.data import model_path, rig_path


def test_simulate_writes_a_log_and_a_plot(tmp_path) -> None:
    log = tmp_path / "run.mcap"
    png = tmp_path / "run.png"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "twin",
            "simulate",
            str(rig_path("field-5200m")),
            "--model",
            str(model_path("field-model1")),
            "--srpm",
            "120",
            "--wob",
            "244.2e3",
            "--duration",
            "30",
            "--start",
            "rest",
            "--out",
            str(log),
            "--plot",
            str(png),
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    assert "SS" in out.stdout
    ss = float(out.stdout.split("SS ")[1].split(" %")[0])
    assert ss > 100  # the field sample in full stick-slip
    assert png.stat().st_size > 20_000
    read = read_log(log)
    counts = read.counts()
    assert counts["surface"] == counts["downhole"] >= 30 * 100
    assert "field-5200m" in json.dumps(dict(read.metadata["rig"]))
    bit_rpm = [json.loads(m.data)["rpm"] for m in read.of_topic("downhole")]
    assert min(bit_rpm) == pytest.approx(0.0, abs=1e-9)  # the bit sticks
    assert max(bit_rpm) > 240.0  # and spins free at more than twice SRPM


def test_simulate_reports_a_bad_model_in_one_line(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("bit_rock: {law: colomb}\n")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "twin",
            "simulate",
            str(rig_path("field-5200m")),
            "--model",
            str(bad),
            "--srpm",
            "120",
            "--wob",
            "1e5",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1
    assert "bad.yaml" in out.stderr and "did you mean coulomb" in out.stderr
