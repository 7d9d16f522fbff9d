"""Every role's health reaches ``twin status`` under each router configuration of
``deploy/zenoh``: a loss counter that never arrives is a loss nobody sees.

For each file the rig's services run as subprocesses with the client options a site would
give them (the role's file, the user of its role, or a plain loopback endpoint), a replay
stands in for the acquisition, and the status observer that ``twin status`` runs watches
through the viewer's client. ``shore-router.json5`` is the shore side: it dials the rig
router (``mtls-acl.json5``) as the viewer, and the status is taken through it."""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import zenoh

from replay.mcaplog import read_log
from replay.player import REPLAY_SERVICE
from replay.zenoh_io import free_endpoint, service_settings
from twin.generator import GenerateSettings, generate

RIG = "health-rig"
LIVE_SERVICES = ("twin", "alerts", "recorder")  # hold a liveliness token
BOUND_S = 20.0  # every service reports each second; the rest is margin for a busy host


@pytest.fixture(scope="module")
def short_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("health") / "field.mcap"
    generate(GenerateSettings("field", duration_s=3.0, seed=4, surface_hz=50.0), out)
    return out


def userpass_file(deployment: Any, role: str) -> Path:
    """``client-userpass.json5`` logged in as ``role`` (the file's user is the viewer)."""
    text = deployment.file("client-userpass.json5").read_text()
    assert 'user: "viewer", password: "test-only-viewer-pw"' in text
    path = deployment.out / f"client-userpass-{role}.json5"
    path.write_text(
        text.replace(
            'user: "viewer", password: "test-only-viewer-pw"',
            f'user: "{role}", password: "test-only-{role}-pw"',
        )
    )
    return path


def shore_file(deployment: Any, rig_port: int) -> tuple[Path, int]:
    """``shore-router.json5`` listening on a free loopback port and dialling the rig router
    at ``rig_port`` instead of the example rig hosts."""
    text = deployment.source("shore-router.json5")
    listen = "tls/0.0.0.0:7447"
    rigs = '"tls/rig-a.example.net:7447", "tls/rig-b.example.net:7447"'
    assert listen in text and rigs in text, "shore-router.json5 changed its endpoints"
    port = int(free_endpoint().rsplit(":", 1)[1])
    path = deployment.out / "shore-router.json5"
    path.write_text(
        text.replace(listen, f"tls/127.0.0.1:{port}")
        .replace(rigs, f'"tls/127.0.0.1:{rig_port}"')
        .replace('"certs/', f'"{deployment.certs}/')
    )
    return path, port


def role_files(deployment: Any, name: str) -> Callable[[str], list[str]]:
    """The client options of a role under router file ``name``."""
    if name in ("mtls-acl.json5", "mtls.json5"):
        return lambda role: ["--config", str(deployment.file(f"client-{role}.json5"))]
    if name == "tls.json5":
        return lambda role: ["--config", str(deployment.file("client-tls.json5"))]
    if name == "userpass.json5":
        return lambda role: ["--config", str(userpass_file(deployment, role))]
    if name == "dev-loopback.json5":
        return lambda role: ["--connect", deployment.endpoint("tcp")]
    raise AssertionError(f"no client options for {name}")


def viewer_config(options: list[str]) -> zenoh.Config:
    """The zenoh configuration ``twin status`` builds from these client options."""
    flag, value = options
    connect, config_file = (None, value) if flag == "--config" else ([value], None)
    return service_settings(connect, config_file).config()


ROUTER_FILES = [
    "mtls-acl.json5",
    "mtls.json5",
    "tls.json5",
    "userpass.json5",
    "dev-loopback.json5",
    "shore-router.json5",
]


@pytest.mark.parametrize("router_file", ROUTER_FILES)
def test_every_roles_health_reaches_twin_status(
    router_file: str,
    deployment: Any,
    start_router: Callable[[str], Any],
    start_service: Callable[..., Any],
    start_rig_services: Callable[..., Any],
    watch_status: Callable[..., Any],
    short_log: Path,
) -> None:
    if router_file == "shore-router.json5":
        start_router("mtls-acl.json5")
        options = role_files(deployment, "mtls-acl.json5")
        shore, shore_port = shore_file(deployment, deployment.port)
        start_service("router", "--config", str(shore), ready="listening on")
        viewer = ["--config", str(deployment.file("client-viewer.json5", shore_port))]
    else:
        start_router(router_file)
        options = role_files(deployment, router_file)
        viewer = options("viewer")
    start_rig_services(RIG, options)
    with zenoh.open(viewer_config(viewer)) as session:
        services = watch_status(session, RIG)
        replay = start_service(
            "replay", str(short_log), "--rig-id", RIG, *options("acquisition"), "--rate", "10",
            "--no-progress", "--wait-subscriber", "10",
        )  # fmt: skip
        assert replay.proc.wait(timeout=60) == 0, replay.output
        n_surface = read_log(short_log).counts()["surface"]
        deadline = time.monotonic() + BOUND_S
        while True:
            seen = services()
            live = {name: seen.get(name) for name in LIVE_SERVICES}
            done = (
                REPLAY_SERVICE in seen
                and seen[REPLAY_SERVICE].status == "finished"
                and all(
                    s is not None and s.alive and s.counters and s.rates_hz for s in live.values()
                )
                # the recorder's own counters too: its losses would be invisible otherwise
                and all(
                    live[n].counters.get("received_surface") == n_surface
                    for n in ("twin", "recorder")
                )
            )
            if done:
                break
            assert time.monotonic() < deadline, f"{router_file}: status after {BOUND_S} s: {seen}"
            time.sleep(0.2)
    for name, s in live.items():
        assert s.status not in (None, "silent"), f"{router_file}: {name}: {s}"
    assert re.search(rf"surface {n_surface}\b", replay.output), replay.output
