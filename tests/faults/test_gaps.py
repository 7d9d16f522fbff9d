"""Gaps and clock steps: a log with a pause of hours through the offline commands, and a
source whose clock steps forward and back into the live twin on a real router."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from replay.mcaplog import read_log
from twin.data import model_path

GAP_AT_S = 10_000.0
OFFLINE_TIMEOUT_S = 120.0  # stepping the grid through the gap took longer than this


def _shifted(
    rewrite_log: Callable[..., Path],
    src: Path,
    out: Path,
    offset_s: Callable[[float], float],
    receipt_too: bool = False,
) -> Path:
    """``src`` with each message's payload ``t_ns`` (the source's clock) moved by
    ``offset_s(t)``, t in s from the first message; the log times (the replay's pacing)
    stay, unless ``receipt_too`` (a file as the project's writers make it, log time = t_ns)."""
    t0 = read_log(src).in_time_order()[0].log_time_ns

    def edit(topic: str, log_ns: int, fields: dict[str, Any]) -> tuple[int, dict[str, Any]]:
        off = round(offset_s((log_ns - t0) * 1e-9) * 1e9)
        if "t_ns" in fields:
            fields["t_ns"] += off
        return (log_ns + off if receipt_too else log_ns), fields

    return rewrite_log(src, out, edit)


def test_a_gap_of_hours_in_a_log_is_a_restart_of_estimator_and_alerts(
    outage_log: Path,
    rewrite_log: Callable[..., Path],
    tmp_path: Path,
    fault_row: Callable[..., None],
    twin: Callable[..., subprocess.CompletedProcess[str]],
) -> None:
    # the last 8 s of the log come GAP_AT_S later (as a far-off extra stretch of rows)
    gap_log = _shifted(
        rewrite_log,
        outage_log,
        tmp_path / "gap.mcap",
        lambda t: GAP_AT_S - 16.0 if t >= 16.0 else 0.0,
        receipt_too=True,
    )
    est_out = tmp_path / "est.mcap"
    model = str(model_path("field-model1"))
    done = twin(
        "estimate",
        str(gap_log),
        "--model",
        model,
        "--score",
        "--out",
        str(est_out),
        timeout_s=OFFLINE_TIMEOUT_S,
    )
    scores = json.loads(done.stdout)
    assert scores["gaps"] == 1
    span = scores["gap_spans"][0]
    assert 15.0 < span["from_s"] < 16.0 and span["to_s"] == pytest.approx(GAP_AT_S, abs=0.1)
    gap_lines = [ln for ln in done.stderr.splitlines() if "gap: no data" in ln]
    assert len(gap_lines) == 1, done.stderr
    after = [
        json.loads(m.data)
        for m in read_log(est_out).of_topic("bit_state")
        if json.loads(m.data)["t_ns"] - read_log(gap_log).in_time_order()[0].log_time_ns
        > GAP_AT_S * 1e9
    ]
    assert len(after) > 300  # the estimates resume after the gap (50 Hz for 8 s)

    alerts = twin("alerts", "--offline", str(gap_log), "--json", timeout_s=OFFLINE_TIMEOUT_S)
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


# the source's clock: right until 5 s, +1 h from 5 s, 10 s back from 9 s, reset at 21 s
FORWARD_S, BACK_S, RESET_S = 5.0, 9.0, 21.0
CLOCK_STEP_S, STEP_BACK_S = 3600.0, 10.0


def _source_clock(t: float) -> float:
    if t < FORWARD_S:
        return 0.0
    if t < BACK_S:
        return CLOCK_STEP_S
    return CLOCK_STEP_S - STEP_BACK_S if t < RESET_S else 0.0


def test_a_clock_step_at_the_source_restarts_the_live_twin_forward_and_back(
    fleet: Any,
    zenoh_router: str,
    outage_log: Path,
    rewrite_log: Callable[..., Path],
    tmp_path: Path,
    fault_row: Callable[..., None],
) -> None:
    log = _shifted(rewrite_log, outage_log, tmp_path / "clock.mcap", _source_clock)
    rig = "clock"
    twin = fleet.twin(rig, zenoh_router)
    lst = fleet.listen(zenoh_router, fleet.keys(rig))
    replay = fleet.replay(log, rig, zenoh_router, "2")
    assert replay.proc.wait(timeout=120) == 0, replay.output

    def counters() -> dict[str, int]:
        return fleet.counters(lst.last_json("twin"))

    n_surface = sum(1 for m in read_log(log).messages if m.topic == "surface")
    lst.wait(
        "twin health with every surface sample",
        lambda: (
            counters().get("received_surface", 0) + counters().get("rejected_backwards_surface", 0)
            >= n_surface
        ),
        30,
    )
    c = counters()
    health = lst.last_json("twin")
    # forward +1 h and the reset back: two restarts; the 10 s step back: rejects
    assert c["gaps"] == 2, c
    assert c["clock_steps_back"] >= 1, c
    rejected = c["rejected_backwards_surface"]
    assert 0.8 * STEP_BACK_S * 50 <= rejected <= 1.2 * STEP_BACK_S * 50, c
    assert "gap:" in health.get("message", ""), health
    twin.wait_for("gap: no data", 5)
    twin.wait_for("gap: the clock stepped back", 5)
    t0 = read_log(log).in_time_order()[0].log_time_ns
    fresh = [g.json() for g in lst.items("bit_state") if not g.json().get("stale")]
    rel = [(b["t_ns"] - t0) * 1e-9 for b in fresh]
    # estimates in every stretch of the source clock: before, after +1 h, after the reset
    after_forward = [t for t in rel if t > CLOCK_STEP_S + FORWARD_S]
    after_reset = [t for t in rel if RESET_S < t < CLOCK_STEP_S]
    assert any(t < FORWARD_S for t in rel) and after_forward and after_reset
    fault_row(
        "a clock step at the source (+1 h, then 10 s back, then reset)",
        f"the 10 s stepped back: {rejected} surface samples rejected `backwards`",
        f"twin health: gaps {c['gaps']}, clock_steps_back {c['clock_steps_back']}, "
        "the last gap in its message; a line per gap",
        f"estimates resume at once after each restart ({len(after_reset)} after the reset)",
    )
