"""The alert node on generated MCAP logs with truth: stick-slip raise/clear timing and class
accuracy, formation-change detection delay, no false alarms across set-point steps."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from replay import codec
from replay.mcaplog import LogWriter, read_log
from twin.alerts.node import AlertSettings, NodeConfig
from twin.alerts.offline import log_t0_ns, run_offline
from twin.alerts.scoring import class_accuracy, episodes, truth_index
from twin.alerts.stickslip import StickSlipSettings, load_map

MakeLog = Callable[..., Path]
SS = StickSlipSettings()


def _kind(records: list[dict], kind: str) -> list[dict]:
    return [r for r in records if r["kind"] == kind]


@pytest.mark.parametrize(
    ("scenario", "seed"),
    [("aberdeen-onoff", 1), ("aberdeen-onoff", 2), ("aberdeen-lab", 3), ("field", 1), ("field", 2)],
)
def test_stick_slip_raise_clear_and_class_against_truth(
    make_log: MakeLog, record_result: Callable[..., None], scenario: str, seed: int
) -> None:
    path = make_log(scenario, seed)
    log = read_log(path)
    truth = truth_index(log, log_t0_ns(log))
    eps = episodes(truth)
    p = truth.period_s
    end_of_log = float(truth.t_s[-1])
    result = run_offline(path, NodeConfig())
    ss = _kind(result.records, "stick_slip")
    assert eps and len(ss) == len(eps), (eps, ss)  # one alert per episode: no flapping
    for ep, rec in zip(eps, ss, strict=True):
        assert rec["convention"] == "srpm"
        assert rec["t_raise_s"] <= ep.onset_s + 2 * p, (rec["t_raise_s"], ep, p)
        if ep.end_s < end_of_log - 2 * p:
            assert rec["t_clear_s"] is not None
            assert ep.end_s - p <= rec["t_clear_s"] <= ep.end_s + 2 * p, (rec["t_clear_s"], ep, p)
        else:
            assert rec["t_clear_s"] is None
        assert class_accuracy(rec, truth, SS, end_of_log) >= 0.9
        assert rec["evidence"]["period_s"] == pytest.approx(p, rel=0.25)
        record_result(
            "alerts_stick_slip",
            scenario=scenario,
            seed=seed,
            period_s=p,
            raise_delay_periods=(rec["t_raise_s"] - ep.onset_s) / p,
            clear_delay_periods=None
            if rec["t_clear_s"] is None
            else (rec["t_clear_s"] - ep.end_s) / p,
            class_accuracy=class_accuracy(rec, truth, SS, end_of_log),
        )
    # stable stretches, a WOB step, RPM steps and stick-slip on/off: no formation alarm
    assert _kind(result.records, "formation_change") == []


@pytest.mark.parametrize(
    ("t_change_s", "mu_scale", "seed"), [(100.0, 1.25, 3), (100.0, 0.8, 4), (105.0, 1.2, 5)]
)
def test_formation_change_detected_within_10_s(
    make_log: MakeLog,
    record_result: Callable[..., None],
    t_change_s: float,
    mu_scale: float,
    seed: int,
) -> None:
    effect = ("formation_change", {"t": t_change_s, "mu_scale": mu_scale})
    path = make_log("aberdeen-onoff", seed, (effect,))
    result = run_offline(path, NodeConfig())
    (rec,) = _kind(result.records, "formation_change")
    assert t_change_s < rec["t_raise_s"] <= t_change_s + 10.0
    ev = rec["evidence"]
    assert "mu" in ev["changed"]
    assert ev["quantities"]["mu_change_pct"] == pytest.approx((mu_scale - 1) * 100, abs=5)
    assert ev["confidence"] >= 0.9
    assert t_change_s - 1.0 <= ev["t_change_s"] <= rec["t_raise_s"]
    if rec["t_clear_s"] is not None:  # cleared once the new formation is learnt
        assert rec["t_clear_s"] > rec["t_raise_s"]
        assert ev["learnt"]["mu_after"] == pytest.approx(ev["quantities"]["mu_after"], rel=0.05)
    assert len(_kind(result.records, "stick_slip")) == 1  # the schedule's own episode
    record_result(
        "alerts_formation_stable",
        seed=seed,
        t_change_s=t_change_s,
        mu_scale=mu_scale,
        delay_s=rec["t_raise_s"] - t_change_s,
        mu_change_pct=ev["quantities"]["mu_change_pct"],
        confidence=ev["confidence"],
    )


@pytest.mark.parametrize(("mu_scale", "seed"), [(1.25, 1), (0.8, 4)])
def test_formation_change_in_full_stick_slip_detected_within_10_s(
    make_log: MakeLog, record_result: Callable[..., None], mu_scale: float, seed: int
) -> None:
    # field string in stick-slip from ~12 s to the end; the schedule's WOB step at 200 s
    # (seed 4 once took the first cycles after it for a change), the change at 300 s
    effect = ("formation_change", {"t": 300.0, "mu_scale": mu_scale})
    path = make_log("field", seed, (effect,), duration_s=400.0)
    result = run_offline(path, NodeConfig())
    (ss,) = _kind(result.records, "stick_slip")
    assert ss["t_raise_s"] < 20.0 and ss["t_clear_s"] is None
    (rec,) = _kind(result.records, "formation_change")  # and none at the WOB step
    assert 300.0 < rec["t_raise_s"] <= 310.0, rec
    assert rec["evidence"]["quantities"]["mu_change_pct"] == pytest.approx(
        (mu_scale - 1) * 100, abs=5
    )
    record_result(
        "alerts_formation_stick_slip",
        seed=seed,
        t_change_s=effect[1]["t"],
        mu_scale=mu_scale,
        delay_s=rec["t_raise_s"] - effect[1]["t"],
        mu_change_pct=rec["evidence"]["quantities"]["mu_change_pct"],
        confidence=rec["evidence"]["confidence"],
    )


def test_cli_prints_the_scorable_json_alerts_and_gaps(make_log: MakeLog) -> None:
    path = make_log("aberdeen-onoff", 3, (("formation_change", {"t": 100.0, "mu_scale": 1.25}),))
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "twin",
            "alerts",
            "--offline",
            str(path),
            "--json",
            "--convention",
            "mean",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["damage"] == {}  # a clean file
    assert doc["gaps"] == 0 and doc["gap_spans"] == []
    out = doc["alerts"]
    assert {r["kind"] for r in out} == {"stick_slip", "formation_change"}
    for r in out:
        assert set(r) >= {
            "kind",
            "t_raise_s",
            "t_clear_s",
            "severity",
            "ss_pct",
            "convention",
            "evidence",
        }
    (ss,) = [r for r in out if r["kind"] == "stick_slip"]
    assert ss["convention"] == "mean" and ss["severity"] in ("moderate", "severe")
    assert "downhole: 12000 accepted" in done.stderr


def test_bad_cli_input_is_a_clear_error(tmp_path: Path, twin_any: Callable[..., Any]) -> None:
    bad = tmp_path / "map.json"
    bad.write_text("{")
    done = twin_any("alerts", "--offline", str(tmp_path / "none.mcap"), timeout_s=60)
    assert done.returncode == 2 and "none.mcap: cannot read" in done.stderr


def _estimates_from_truth(src: Path, out: Path) -> None:
    """A bit_state log as a perfect estimator would give it (the truth, on its clock)."""
    with LogWriter(out) as w:
        for m in read_log(src).of_topic("truth"):
            t = json.loads(m.data)
            w.write_fields(
                "bit_state",
                {
                    "t_ns": t["t_ns"],
                    "bit_rpm": t["bit_rpm"],
                    "bit_rpm_std": 0.1,
                    "tob_nm": t["tob_nm"],
                    "tob_nm_std": 0.01,
                    "mode": "fused",
                    "innovation": {"nis": 1.0, "dof": 2},
                },
            )


@pytest.mark.parametrize("source", ["bit_state", "auto"])
def test_estimates_drive_the_node(make_log: MakeLog, tmp_path: Path, source: str) -> None:
    path = make_log("aberdeen-onoff", 4, (("formation_change", {"t": 100.0, "mu_scale": 0.8}),))
    est = tmp_path / "est.mcap"
    _estimates_from_truth(path, est)
    config = NodeConfig(AlertSettings(bit_source=source))
    result = run_offline(path, config, estimates=est)
    assert result.counts["bit_state"]["accepted"] == 12000
    (ss,) = _kind(result.records, "stick_slip")
    assert 52.0 < ss["t_raise_s"] < 56.0 and 81.0 < ss["t_clear_s"] < 85.0
    (fc,) = _kind(result.records, "formation_change")
    assert 100.0 < fc["t_raise_s"] <= 110.0


def test_damaged_messages_are_counted_not_fatal(make_log: MakeLog, tmp_path: Path) -> None:
    src = read_log(make_log("aberdeen-onoff", 1))
    out = tmp_path / "damaged.mcap"
    with LogWriter(out) as w:
        for i, m in enumerate(src.in_time_order()):
            w.write(m.topic, m.log_time_ns, m.data)
            if m.topic == "downhole" and i % 500 == 0:
                w.write("downhole", m.log_time_ns + 1, b"{not json")
                w.write("downhole", m.log_time_ns + 2, b'{"t_ns": 5, "rpm": 1e9}')
                old = {**json.loads(m.data), "t_ns": m.log_time_ns - 10**9}
                w.write("downhole", m.log_time_ns + 3, json.dumps(old).encode())  # backwards
    result = run_offline(out, NodeConfig())
    c = result.counts["downhole"]
    assert (
        c["malformed"] > 0
        and c.get("impossible", 0) + c.get("schema", 0) > 0
        and c["backwards"] > 0
    )
    assert c["accepted"] == 12000
    (ss,) = _kind(result.records, "stick_slip")
    assert 52.0 < ss["t_raise_s"] < 56.0


def test_alert_messages_follow_the_schema(make_log: MakeLog) -> None:
    path = make_log("aberdeen-onoff", 3, (("formation_change", {"t": 100.0, "mu_scale": 1.25}),))
    result = run_offline(path, NodeConfig(AlertSettings(stick_slip=replace(SS, update_every_s=5))))
    states = [(a["kind"], a["state"]) for a in result.alerts]
    assert ("stick_slip", "raised") in states and ("stick_slip", "updated") in states
    assert ("stick_slip", "cleared") in states and ("formation_change", "cleared") in states
    for a in result.alerts:
        assert codec.check_fields("alert", a) is None, a
        assert a["t_raise_ns"] <= a["t_ns"]


def test_stick_slip_alert_advises_from_the_stability_map(make_log: MakeLog, tmp_path: Path) -> None:
    smap = tmp_path / "map.json"
    smap.write_text(
        json.dumps(
            {
                "srpm_rpm": [20.0, 40.0, 54.0, 70.0],
                "wob_n": [180.0, 260.0],
                "ss_pct": [[120.0, 60.0, 2.0, 1.0], [150.0, 110.0, 3.0, 1.0]],
                "convention": "srpm",
            }
        )
    )
    result = run_offline(make_log("aberdeen-onoff", 1), NodeConfig(stability_map=load_map(smap)))
    raised = next(a for a in result.alerts if a["kind"] == "stick_slip")
    assert raised["state"] == "raised" and raised["metrics"]["srpm_rpm"] == 20.0
    adv = raised["advice"]
    assert adv[0]["action"] == "raise_rpm" and adv[0]["srpm_rpm"] == 54.0
    assert adv[0]["wob_n"] == 260.0 and adv[0]["ss_pct"] < 25
    assert "raise RPM to 54" in raised["message"]
    (rec,) = _kind(result.records, "stick_slip")
    assert rec["evidence"]["advice"]  # the latest advice travels with the record


def test_a_gap_restarts_the_node_and_clears_a_raised_alert(make_log: MakeLog) -> None:
    from twin.alerts.node import NodeState, step

    log = read_log(make_log("aberdeen-onoff", 3))
    dec = codec.Decoder(clock_ns=None)
    msgs = [dec.decode(m.topic, m.data) for m in log.in_time_order()]
    msgs = [m for m in msgs if isinstance(m, codec.Message) and m.topic != "truth"]
    st, alerts = NodeState(), []
    half = len(msgs) // 2
    for m in msgs[:half]:
        st, out = step(st, m)
        alerts += out
    raised = st.active is not None
    gap_ns = round(1e4 * 1e9)
    first_after: int | None = None
    for m in msgs[half:]:
        st, out = step(st, codec.Message(m.topic, m.t_ns + gap_ns, m.fields))
        alerts += out
        if st.gap_count and first_after is None:
            first_after = st.last_speed_ns
            # no window holds a sample from before the gap
            assert st.ss.samples.since(-1e300).shape[0] == 1
            assert st.fm.samples.since(-1e300)[:, 0].min() >= first_after * 1e-9
    assert st.gap_count == 1 and st.gaps[0].duration_s > 1e4 - 10
    cleared = [a for a in alerts if "without data (gap)" in a["message"]]
    assert len(cleared) == int(raised)
