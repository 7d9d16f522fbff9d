"""The live twin against a real router, with ``twin replay`` as the source."""

from __future__ import annotations

import json
import shutil
import signal
import threading
import time
from pathlib import Path

import pytest
import zenoh

from replay import codec
from replay.mcaplog import read_log
from replay.topics import alive_key, key
from replay.zenoh_io import ZenohSettings, open_session
from twin.data import model_path, rig_path
from twin.generator import GenerateSettings, generate

RIG_ID = "svc-test"


@pytest.fixture(scope="module")
def field_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("svc") / "field.mcap"
    generate(GenerateSettings("field", duration_s=16.0, seed=3, surface_hz=50.0), out)
    return out


def test_service_publishes_bit_state_for_every_surface_sample_and_reloads(
    zenoh_router: str, start_service, field_log: Path, tmp_path: Path
) -> None:
    model = tmp_path / "model.yaml"
    shutil.copy(model_path("field-model1"), model)
    svc = start_service(
        "run",
        "--rig",
        str(rig_path("field-5200m")),
        "--model",
        str(model),
        "--rig-id",
        RIG_ID,
        "--connect",
        zenoh_router,
        ready="ready",
    )
    session = open_session(ZenohSettings("client", connect=(zenoh_router,)))
    got: list[codec.Message | codec.Reject] = []
    health: list[dict] = []
    lock = threading.Lock()

    def on_bit(sample: zenoh.Sample) -> None:
        with lock:
            got.append(codec.parse("bit_state", sample.payload.to_bytes()))

    def on_health(sample: zenoh.Sample) -> None:
        with lock:
            health.append(json.loads(sample.payload.to_bytes()))

    try:
        sub = session.declare_subscriber(key(RIG_ID, "bit_state"), on_bit)
        sub_h = session.declare_subscriber(key(RIG_ID, "health", service="twin"), on_health)
        alive = list(session.liveliness().get(alive_key(RIG_ID, "twin"), timeout=5.0))
        assert any(r.ok is not None for r in alive), "no liveliness token of the service"
        rep = start_service(
            "replay",
            str(field_log),
            "--rig-id",
            RIG_ID,
            "--connect",
            zenoh_router,
            "--rate",
            "4",
            "--no-progress",
        )
        assert rep.proc.wait(timeout=60) == 0, rep.output
        n_surface = read_log(field_log).counts()["surface"]
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            with lock:
                if len(got) >= n_surface:
                    break
            time.sleep(0.2)
        with lock:
            msgs = list(got)
        assert all(isinstance(m, codec.Message) for m in msgs), msgs[:3]
        # one estimate per surface sample; 1 s after the replay's last sample the service
        # says its estimate is stale (flagged, on the same topic), which a slow host may
        # show before the loop above looks
        msgs = [m for m in msgs if not m.get("stale")]  # type: ignore[union-attr]
        assert len(msgs) == n_surface
        assert {m["mode"] for m in msgs} <= {"fused", "surface-only"}
        assert "fused" in {m["mode"] for m in msgs}  # sensor settings came from the replay
        assert all(m["bit_rpm_std"] >= 0 for m in msgs)

        # a user edits the model: the service reloads it without restarting
        model.write_text(model.read_text().replace("effects: []", "effects: [{name: stribeck}]"))
        svc.wait_for("reloaded model .*stribeck", timeout_s=10)
        svc.proc.send_signal(signal.SIGHUP)
        deadline = time.monotonic() + 10
        while sum("reloaded model" in line for line in svc.lines) < 2:
            assert time.monotonic() < deadline, svc.output
            time.sleep(0.1)
        time.sleep(1.5)
        with lock:
            last = health[-1]
        assert last["service"] == "twin" and last["status"] in ("ok", "degraded")
        assert last["counters"]["model_reloads"] == 2
        assert last["counters"]["received_surface"] == n_surface
        sub.undeclare()
        sub_h.undeclare()
    finally:
        session.close()
    assert svc.stop() == 0


def test_streams_are_taken_in_sample_order_whatever_their_arrival_order(
    field_log: Path,
) -> None:
    """Zenoh calls each subscriber back on its own thread: at full replay speed a whole
    stretch of one stream can arrive before the other. The worker merges the streams by
    sample time, so the service estimates what the offline run over the log does, in real
    time and smoothed (the service's smoother runs in a process of its own)."""
    from twin.estimate.config import FilterConfig
    from twin.estimate.offline import config_for_log, run_log
    from twin.physics.model import load_model
    from twin.rig import load_rig
    from twin.services.twin_service import TwinService

    log = read_log(field_log)
    config = config_for_log(log, FilterConfig())
    offline = run_log(log, load_model(model_path("field-model1")), config)
    session = open_session(ZenohSettings("peer", listen=("tcp/127.0.0.1:0",)))
    got: list[float] = []
    smoothed: list[dict] = []
    try:
        session.declare_subscriber(
            key("merge", "bit_state"),
            lambda s: got.append(json.loads(s.payload.to_bytes())["bit_rpm"]),
        )
        session.declare_subscriber(
            key("merge", "bit_state_smoothed"),
            lambda s: smoothed.append(json.loads(s.payload.to_bytes())),
        )
        svc = TwinService(
            session,
            "merge",
            load_rig(rig_path("field-5200m")),
            model_path("field-model1"),
            config,
            say=lambda _: None,
            sensors_from_replay=False,
            queue_size=100_000,
        )
        svc.start()
        for topic in ("downhole", "surface"):  # all of one stream, then all of the other
            for m in log.of_topic(topic):
                svc.receive(topic, m.data)
        svc.process_pending()
        # the smoother's last answers come back while the worker has nothing else to do
        deadline = time.monotonic() + 10
        want_smoothed = len(offline.smoothed) - 300  # all but the smoother's lag and block
        while len(smoothed) < want_smoothed and time.monotonic() < deadline:
            svc.process_pending()
            time.sleep(0.05)
        counters = svc.health()["counters"]
        svc.stop()
    finally:
        session.close()
    assert counters.get("stale_surface", 0) == 0, counters
    assert counters["published_bit_state"] == log.counts()["surface"]
    deadline = time.monotonic() + 5
    while len(got) < len(offline.estimates) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert got == pytest.approx([e.bit_rpm for e in offline.estimates], abs=1e-9)
    assert len(smoothed) >= want_smoothed
    assert counters["smoother_dropped"] == counters["smoother_lost"] == 0
    by_t = {e.t_ns: e for e in offline.smoothed}
    for m in smoothed:
        e = by_t[m["t_ns"]]
        assert (m["bit_rpm"], m["bit_rpm_std"], m["tob_nm"]) == pytest.approx(
            (e.bit_rpm, e.bit_rpm_std, e.tob_nm), abs=1e-9
        )
