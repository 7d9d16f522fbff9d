"""A shore router linked to two rig routers (deploy/zenoh/shore-router.json5, its TLS
endpoints swapped for loopback TCP) delivers every rig's ``drill/*/twin/bit_state``."""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path

import zenoh

from replay.zenoh_io import ZenohSettings, open_session

SHORE = Path(__file__).parents[2] / "deploy" / "zenoh" / "shore-router.json5"


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_shore_router_subscribes_to_many_rigs(fleet, tmp_path: Path) -> None:
    rigs = {"rig-a": f"tcp/127.0.0.1:{_port()}", "rig-b": f"tcp/127.0.0.1:{_port()}"}
    for endpoint in rigs.values():
        fleet.router(endpoint)
    shore_ep = f"tcp/127.0.0.1:{_port()}"
    cfg = zenoh.Config.from_file(str(SHORE))
    cfg.insert_json5("connect/endpoints", json.dumps(list(rigs.values())))
    cfg.insert_json5("transport/link/protocols", json.dumps(["tcp"]))
    config = tmp_path / "shore.json5"
    config.write_text(str(cfg))  # the file's settings as JSON, loopback TCP instead of TLS
    fleet.router(shore_ep, "--config", str(config))

    viewer = fleet.listen(shore_ep, {"bit_state": "drill/*/twin/bit_state"})
    sessions = {r: open_session(ZenohSettings("client", connect=(ep,))) for r, ep in rigs.items()}
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            for rig, s in sessions.items():
                s.put(f"drill/{rig}/twin/bit_state", json.dumps({"rig": rig}))
                s.put(f"drill/{rig}/surface", json.dumps({"rig": rig}))  # not subscribed
            seen = {g.json()["rig"] for g in viewer.items("bit_state")}
            if seen == set(rigs):
                break
            time.sleep(0.2)
    finally:
        for s in sessions.values():
            s.close()
    assert {g.json()["rig"] for g in viewer.items("bit_state")} == set(rigs)
