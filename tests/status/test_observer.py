"""``twin status`` against real services on a real router (loopback, random port): live
services from liveliness, their counter rates, the twin's filter health and the last alert;
and a clear failure when no router answers."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from twin.data import model_path, rig_path
from twin.generator import GenerateSettings, generate

Service = Any  # tests/conftest.py's Service
RIG = "statusrig"


@pytest.fixture(scope="module")
def field_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("status") / "field.mcap"
    generate(GenerateSettings("field", duration_s=30.0, seed=2), path)
    return path


@pytest.fixture
def running_rig(
    zenoh_router: str, start_service: Callable[..., Service], field_log: Path, tmp_path: Path
) -> tuple[str, dict[str, Service]]:
    """Recorder, twin and alert node on the router, and a looping replay feeding them."""
    common = ("--rig-id", RIG, "--connect", zenoh_router)
    rig = str(rig_path("field-5200m"))
    services = {
        "record": start_service("record", *common, "--out", str(tmp_path / "rec")),
        "twin": start_service(
            "run", *common, "--rig", rig, "--model", str(model_path("field-model1"))
        ),
        "alerts": start_service("alerts", *common, "--rig", rig),
    }
    services["record"].wait_for("^recording drill/", 60)
    services["twin"].wait_for(": ready$", 60)
    services["alerts"].wait_for("alerts service ready", 60)
    services["replay"] = start_service(
        "replay", str(field_log), *common, "--rate", "5", "--loop", "--no-progress"
    )
    # a stick-slip alert is raised 12 s of log in, and updated every 10 s after
    services["alerts"].wait_for("stick_slip", 30)
    return zenoh_router, services


def test_status_lists_the_services_with_rates_filter_and_last_alert(
    running_rig: tuple[str, dict[str, Service]], twin_any: Callable[..., Any]
) -> None:
    endpoint, _ = running_rig
    done = twin_any("status", "--connect", endpoint, "--rig-id", RIG, "--wait", "3.5", "--json")
    assert done.returncode == 0, done.stdout + done.stderr
    (rig,) = json.loads(done.stdout)
    assert rig["rig_id"] == RIG
    services = {s["service"]: s for s in rig["services"]}
    assert services["twin"]["alive"] and services["alerts"]["alive"]
    assert services["recorder"]["alive"] and services["recorder"]["status"] == "ok"
    assert services["recorder"]["rates_hz"]["received_downhole"] > 50
    assert services["twin"]["status"] in ("ok", "degraded")
    assert services["twin"]["rates_hz"]["processed"] > 10  # 5x of 60 messages per log s
    assert services["alerts"]["rates_hz"]["received"] > 10
    assert services["twin"]["counters"]["processed"] > 0
    assert rig["topic_rates_hz"]["bit_state"] > 5 and rig["topic_rates_hz"]["downhole"] > 50
    assert rig["filter"]["mode"] in ("fused", "surface-only")
    assert rig["filter"]["nis_mean"] is not None and rig["filter"]["nis_mean"] >= 0
    assert rig["last_alert"]["kind"] == "stick_slip"
    assert rig["measured_bit_rpm"] is not None

    text = twin_any("status", "--connect", endpoint, "--wait", "3.5")  # every rig, as a table
    assert text.returncode == 0, text.stdout + text.stderr
    assert f"rig {RIG}" in text.stdout
    lines = {line.split()[0]: line for line in text.stdout.splitlines() if line.startswith("  ")}
    assert "yes" in lines["twin"] and "processed" in lines["twin"]
    assert "yes" in lines["alerts"] and "yes" in lines["recorder"]
    assert "last alert: stick_slip" in text.stdout
    assert "NIS mean" in text.stdout


def test_status_without_a_router_fails_clearly(
    closed_endpoint: str, twin_any: Callable[..., Any]
) -> None:
    done = twin_any("status", "--connect", closed_endpoint, "--wait", "0")
    assert done.returncode != 0
    assert "no Zenoh router answers" in done.stderr and closed_endpoint in done.stderr
    assert done.stdout == ""
