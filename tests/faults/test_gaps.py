"""Gaps and clock steps: a log with a pause of hours through the offline commands, and a
source whose clock steps forward and back into the live twin on a real router."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from replay.mcaplog import LogWriter, read_log
from twin.data import model_path
from twin.generator import GenerateSettings, generate

GAP_AT_S = 10_000.0
OFFLINE_TIMEOUT_S = 120.0  # stepping the grid through the gap took longer than this


def _rewritten(src: Path, out: Path, offset_s: Callable[[float], float | None]) -> Path:
    """``src`` with each message's payload ``t_ns`` moved by ``offset_s(t)`` (t: s from the
    first message; None drops it); ``shift_log_time`` moves the log time too."""
    log = read_log(src)
    msgs = log.in_time_order()
    t0 = msgs[0].log_time_ns
    with LogWriter(out) as w:
        for name, value in log.metadata.items():
            w.add_metadata(name, value)
        for m in msgs:
            off = offset_s((m.log_time_ns - t0) * 1e-9)
            if off is None:
                continue
            fields = json.loads(m.data)
            if "t_ns" in fields:
                fields["t_ns"] += round(off * 1e9)
            w.write(m.topic, m.log_time_ns, json.dumps(fields).encode())
    return out


def _twin(*args: str) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(
        [sys.executable, "-m", "twin", *args],
        capture_output=True,
        text=True,
        timeout=OFFLINE_TIMEOUT_S,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done


@pytest.fixture(scope="module")
def base_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("gaps") / "field.mcap"
    generate(
        GenerateSettings("field", duration_s=34.0, seed=3, surface_hz=50.0, downhole_hz=10.0), out
    )
    return out


def test_a_gap_of_hours_in_a_log_is_a_restart_of_estimator_and_alerts(
    base_log: Path, tmp_path: Path, fault_row: Callable[..., None]
) -> None:
    # the last 14 s of the log come GAP_AT_S later (as a far-off extra stretch of rows)
    gap_log = _rewritten(
        base_log, tmp_path / "gap.mcap", lambda t: GAP_AT_S - 20.0 if t >= 20.0 else 0.0
    )
    est_out = tmp_path / "est.mcap"
    done = _twin(
        "estimate",
        str(gap_log),
        "--model",
        str(model_path("field-model1")),
        "--score",
        "--out",
        str(est_out),
    )
    scores = json.loads(done.stdout)
    assert scores["gaps"] == 1
    span = scores["gap_spans"][0]
    assert 19.0 < span["from_s"] < 20.0 and span["to_s"] == pytest.approx(GAP_AT_S, abs=0.1)
    gap_lines = [ln for ln in done.stderr.splitlines() if "gap: no data" in ln]
    assert len(gap_lines) == 1, done.stderr
    after = [
        json.loads(m.data)
        for m in read_log(est_out).of_topic("bit_state")
        if json.loads(m.data)["t_ns"] - read_log(gap_log).in_time_order()[0].log_time_ns
        > GAP_AT_S * 1e9
    ]
    assert len(after) > 500  # the estimates resume after the gap (50 Hz for 14 s)

    alerts = _twin("alerts", "--offline", str(gap_log), "--json")
    doc = json.loads(alerts.stdout)
    assert doc["gaps"] == 1 and doc["gap_spans"][0]["to_s"] > GAP_AT_S - 1.0
    assert "gap: no data" in alerts.stderr
    fault_row(
        "a log with a pause of hours (rows at t = 10 000 s)",
        f"nothing: {len(after)} estimates after the gap",
        f"`twin estimate --score` and `twin alerts --offline --json`: gaps "
        f"{scores['gaps']}, span {span['from_s']:.1f}-{span['to_s']:.0f} s; one stderr line each",
        "estimator and alert node restart at the first sample after the gap, in seconds",
    )
