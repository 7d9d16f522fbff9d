"""The status view renders what the observer collected: a table per rig and JSON."""

from __future__ import annotations

import json

from twin.status.observer import FilterStatus, RigStatus, ServiceStatus
from twin.status.view import table, to_json

ALERT = {
    "kind": "stick_slip",
    "state": "raised",
    "severity": "moderate",
    "message": "bit speed swings",
    "metrics": {"ss_pct": 87.4},
}
RIG = RigStatus(
    rig_id="r1",
    services=(
        ServiceStatus("r1", "twin", alive=True, status="ok", lag_s=0.05, rates_hz={"p": 12.0}),
        ServiceStatus("r1", "alerts", alive=False, drops={"dropped_x": 2}),
    ),
    topic_rates_hz={"bit_state": 10.0, "downhole": 0.0},
    measured_bit_rpm=101.0,
    filter=FilterStatus("fused", 99.5, 2.0, 1.25, stale=False),
    ss_pct=80.0,
    ss_alert_pct=87.4,
    active_alerts=(ALERT,),
    last_alert=ALERT,
    replay_finished=False,
    invalid=0,
)


def test_table_lists_services_rates_filter_and_last_alert() -> None:
    text = table([RIG])
    lines = text.splitlines()
    assert lines[0] == "rig r1"
    twin = next(line for line in lines if line.startswith("  twin"))
    assert "yes" in twin and "ok" in twin and "0.05" in twin and "p 12/s" in twin
    alerts = next(line for line in lines if line.startswith("  alerts"))
    assert " no " in alerts and "drops dropped_x 2" in alerts
    assert "  topics: bit_state 10/s" in lines
    assert "fused, NIS mean 1.25; bit speed measured 101.0 rpm, estimated 99.5 rpm" in text
    assert "last alert: stick_slip raised (moderate SS 87 %): bit speed swings" in text
    assert table([]) == "no live service and no traffic on drill/** during the wait"


def test_json_holds_every_field() -> None:
    (rig,) = json.loads(to_json([RIG]))
    assert rig["rig_id"] == "r1" and rig["ss_pct"] == 80.0
    assert [s["service"] for s in rig["services"]] == ["twin", "alerts"]
    assert rig["filter"]["nis_mean"] == 1.25
