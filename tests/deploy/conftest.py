"""Fixtures of the deployment tests: test certificates made once by the repository's own
script, the ``deploy/zenoh`` files bound to them and to a free loopback port, and routers
started from those files with ``twin router --config``."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from twin.data import model_path, rig_path

REPO = Path(__file__).resolve().parents[2]
ZENOH_DIR = REPO / "deploy" / "zenoh"
CERT_SCRIPT = REPO / "deploy" / "certs" / "make-test-certs.sh"
DEFAULT_PORT = "127.0.0.1:7447"  # the endpoint every file in deploy/zenoh names


@pytest.fixture(scope="session")
def test_certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A test CA, router and role certificates, and an unrelated CA, from the script."""
    out = tmp_path_factory.mktemp("certs")
    done = subprocess.run(
        ["bash", str(CERT_SCRIPT), str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return out


@dataclass(frozen=True)
class Deployment:
    """The ``deploy/zenoh`` files as a site would install them: certificate paths pointing
    at ``certs``, the endpoint moved to ``port``, copies written under ``out``."""

    certs: Path
    port: int
    out: Path

    def endpoint(self, protocol: str = "tls") -> str:
        return f"{protocol}/127.0.0.1:{self.port}"

    @staticmethod
    def source(name: str) -> str:
        """``name`` as shipped in ``deploy/zenoh``."""
        return (ZENOH_DIR / name).read_text()

    def file(self, name: str, port: int | None = None) -> Path:
        """``name`` bound to the certificates and to ``port`` (default: the deployment's)."""
        text = self.source(name)
        assert DEFAULT_PORT in text, f"{name} names no endpoint on {DEFAULT_PORT}"
        bound = (
            text.replace('"certs/', f'"{self.certs}/')
            .replace('"deploy/zenoh/', f'"{ZENOH_DIR}/')
            .replace(DEFAULT_PORT, f"127.0.0.1:{port or self.port}")
        )
        path = self.out / (name if port is None else f"{port}-{name}")
        path.write_text(bound)
        return path

    def client(
        self, name: str, overrides: Mapping[str, object] | None = None, timeout_ms: int = 1000
    ) -> zenoh.Config:
        """A client configuration from ``name`` with ``overrides`` (config path -> value)
        and a short connect timeout, so that a refused connection fails fast."""
        cfg = zenoh.Config.from_file(str(self.file(name)))
        cfg.insert_json5("connect/timeout_ms", str(timeout_ms))
        for path, value in (overrides or {}).items():
            cfg.insert_json5(path, json.dumps(value))
        return cfg


@pytest.fixture
def deployment(test_certs: Path, closed_endpoint: str, tmp_path: Path) -> Deployment:
    port = int(closed_endpoint.rsplit(":", 1)[1])
    return Deployment(test_certs, port, tmp_path)


@dataclass(frozen=True)
class RigServices:
    twin: Any
    alerts: Any
    recorder: Any


@pytest.fixture
def start_rig_services(
    start_service: Callable[..., Any], deployment: Deployment
) -> Callable[[str, Callable[[str], list[str]]], RigServices]:
    """``start_rig_services(rig_id, options)``: the twin, the alert node and the recorder of
    the field rig, each joined with ``options(role)`` (its client options), once all are
    ready. They are started together and waited for together: each takes a second or two to
    import."""

    def start(rig_id: str, options: Callable[[str], list[str]]) -> RigServices:
        rig = str(rig_path("field-5200m"))
        twin = start_service(
            "run", "--rig", rig, "--model", str(model_path("field-model1")), "--rig-id", rig_id,
            *options("twin"),
        )  # fmt: skip
        alerts = start_service("alerts", "--rig-id", rig_id, "--rig", rig, *options("alerts"))
        recorder = start_service(
            "record", "--rig-id", rig_id, "--out", str(deployment.out / "rec"),
            *options("recorder"),
        )  # fmt: skip
        twin.wait_for("ready")
        alerts.wait_for("ready")
        recorder.wait_for("writing")
        return RigServices(twin, alerts, recorder)

    return start


@pytest.fixture
def start_router(start_service: Callable[..., Any], deployment: Deployment) -> Callable[[str], Any]:
    """``start_router("mtls-acl.json5")``: a ``twin router`` serving that file on the port."""

    def start(name: str) -> Any:
        return start_service("router", "--config", str(deployment.file(name)), ready="listening on")

    return start
