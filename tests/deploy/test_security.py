"""The router configurations of ``deploy/zenoh`` against a real ``twin router`` on loopback,
with certificates from ``deploy/certs/make-test-certs.sh``: who may connect, who may
publish and subscribe what, and that a spoofing publisher cannot feed the twin.

Every refusal is paired with an allowed case through the same router (positive control).
A refused connection gives up after ``connect/timeout_ms`` (1 s here)."""

from __future__ import annotations

import ast
import json
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import pytest
import zenoh

from replay.mcaplog import read_log
from replay.topics import alive_key, key, meta_key
from twin.generator import GenerateSettings, generate

RIG = "sec-rig"
SURFACE = key(RIG, "surface")
BIT_STATE = key(RIG, "bit_state")
TWIN_ALL = f"drill/{RIG}/twin/**"
REFUSAL_BOUND_S = 5.0  # a refused open returns after the 1 s connect timeout, with margin


def refused(cfg: zenoh.Config) -> None:
    """Assert that a session cannot be opened, promptly."""
    t0 = time.monotonic()
    with pytest.raises(zenoh.ZError):
        zenoh.open(cfg).close()
    assert time.monotonic() - t0 < REFUSAL_BOUND_S


class Inbox:
    """Payloads (text) a session receives on a key expression."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        self._lock = threading.Lock()
        self._got: list[str] = []
        self._sub = session.declare_subscriber(key_expr, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self._got.append(sample.payload.to_string())

    @property
    def got(self) -> list[str]:
        with self._lock:
            return list(self._got)


def routed(pub: zenoh.Session, key_expr: str, inboxes: list[Inbox], tag: str) -> None:
    """Put ``tag`` on ``key_expr`` until every inbox has it (declarations take a moment to
    reach the router); fail after 5 s."""
    deadline = time.monotonic() + 5.0
    while not all(tag in i.got for i in inboxes):
        assert time.monotonic() < deadline, f"{tag!r} on {key_expr} never arrived"
        pub.put(key_expr, tag)
        time.sleep(0.05)


@contextmanager
def sessions(configs: dict[str, zenoh.Config]) -> Iterator[dict[str, zenoh.Session]]:
    with ExitStack() as stack:
        yield {name: stack.enter_context(zenoh.open(cfg)) for name, cfg in configs.items()}


def role_client(deployment, role: str) -> zenoh.Config:
    return deployment.client(f"client-{role}.json5")


def plain_tcp_client(endpoint: str) -> zenoh.Config:
    """A client with Zenoh's defaults (no TLS, no credentials) dialling ``endpoint``."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"client"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
    cfg.insert_json5("connect/timeout_ms", "1000")
    return cfg


# ------------------------------------------------------------------ who may connect


def test_mtls_acl_admits_only_clients_with_a_certificate_of_the_rig_ca(
    deployment, start_router
) -> None:
    start_router("mtls-acl.json5")
    # positive control: a role certificate of the rig CA connects
    with zenoh.open(role_client(deployment, "acquisition")) as s:
        assert s.info.routers_zid(), "connected but no router"
    # no client certificate (a TLS client that trusts the router)
    refused(deployment.client("client-tls.json5"))
    # a certificate from another CA, even with a role's common name
    certs = deployment.certs
    refused(
        deployment.client(
            "client-acquisition.json5",
            {
                "transport/link/tls/connect_certificate": str(certs / "intruder.pem"),
                "transport/link/tls/connect_private_key": str(certs / "intruder.key"),
            },
        )
    )
    # plain TCP to the TLS port, from a default-configured client
    refused(plain_tcp_client(deployment.endpoint("tcp")))
    # positive control again: the router still serves valid clients after the attempts
    with zenoh.open(role_client(deployment, "viewer")) as s:
        assert s.info.routers_zid()


def test_mtls_refuses_a_client_without_certificate(deployment, start_router) -> None:
    start_router("mtls.json5")
    refused(deployment.client("client-tls.json5"))
    with zenoh.open(role_client(deployment, "twin")) as s:
        assert s.info.routers_zid()


def test_tls_client_refuses_a_router_it_cannot_verify(deployment, start_router) -> None:
    start_router("tls.json5")
    # the router's certificate is not signed by the CA this client trusts
    refused(
        deployment.client(
            "client-tls.json5",
            {"transport/link/tls/root_ca_certificate": str(deployment.certs / "other-ca.pem")},
        )
    )
    with sessions(
        {"pub": deployment.client("client-tls.json5"), "sub": deployment.client("client-tls.json5")}
    ) as s:
        routed(s["pub"], SURFACE, [Inbox(s["sub"], SURFACE)], "over tls")


def test_userpass_refuses_wrong_or_missing_credentials(deployment, start_router) -> None:
    start_router("userpass.json5")
    user, password = "transport/auth/usrpwd/user", "transport/auth/usrpwd/password"
    refused(deployment.client("client-userpass.json5", {password: "wrong"}))
    refused(deployment.client("client-userpass.json5", {user: "nobody"}))
    refused(deployment.client("client-userpass.json5", {user: None, password: None}))
    with sessions(
        {
            "pub": deployment.client("client-userpass.json5"),
            "sub": deployment.client("client-userpass.json5"),
        }
    ) as s:
        routed(s["pub"], SURFACE, [Inbox(s["sub"], SURFACE)], "with password")


def test_dev_loopback_routes_plain_tcp(deployment, start_router) -> None:
    start_router("dev-loopback.json5")
    cfg = plain_tcp_client(deployment.endpoint("tcp"))
    with sessions({"pub": cfg, "sub": cfg}) as s:
        routed(s["pub"], SURFACE, [Inbox(s["sub"], SURFACE)], "plain")


# ------------------------------------------------------------------ who may do what


def test_only_the_acquisition_role_publishes_surface(deployment, start_router) -> None:
    start_router("mtls-acl.json5")
    roles = ("acquisition", "twin", "alerts", "viewer")
    with sessions(
        {
            "consumer": role_client(deployment, "twin"),
            "watcher": role_client(deployment, "viewer"),
            **{r: role_client(deployment, r) for r in roles},
        }
    ) as s:
        # subscribers in their own sessions: a session's own puts never reach the router
        inboxes = [Inbox(s["consumer"], SURFACE), Inbox(s["watcher"], SURFACE)]
        routed(s["acquisition"], SURFACE, inboxes, "acquisition before")
        for role in roles[1:]:
            s[role].put(SURFACE, f"spoofed by {role}")
        routed(s["acquisition"], SURFACE, inboxes, "acquisition after")
        time.sleep(0.3)
        for inbox in inboxes:
            assert not [p for p in inbox.got if p.startswith("spoofed")], inbox.got
        # the same out-of-role sessions publish what their role allows
        routed(s["twin"], BIT_STATE, [Inbox(s["watcher"], BIT_STATE)], "twin output")
        routed(s["alerts"], key(RIG, "alert"), [Inbox(s["watcher"], key(RIG, "alert"))], "alert")


def test_twin_output_reaches_only_roles_allowed_to_read_it(deployment, start_router) -> None:
    start_router("mtls-acl.json5")
    roles = ("twin", "alerts", "viewer", "acquisition")
    with sessions(
        {
            **{r: role_client(deployment, r) for r in roles},
            "wide": role_client(deployment, "alerts"),
        }
    ) as s:
        allowed = [Inbox(s["viewer"], TWIN_ALL), Inbox(s["alerts"], TWIN_ALL)]
        denied = Inbox(s["acquisition"], TWIN_ALL)
        # a subscription wider than the role's rights gets nothing, not the allowed part
        wide = Inbox(s["wide"], f"drill/{RIG}/**")
        routed(s["twin"], BIT_STATE, allowed, "estimate 1")
        routed(s["twin"], BIT_STATE, allowed, "estimate 2")
        time.sleep(0.3)
        assert denied.got == []
        assert wide.got == []
        # positive control for the denied session: it does receive what its role allows
        # (the rig description queries it serves)
        q = s["acquisition"].declare_queryable(
            meta_key(RIG, "rig"), lambda query: query.reply(query.key_expr, "rig: test")
        )
        try:
            # the declaration reaches the router asynchronously: ask until it answers
            deadline = time.monotonic() + 10.0
            answers: list[str] = []
            while not answers and time.monotonic() < deadline:
                replies = s["twin"].get(meta_key(RIG, "rig"), timeout=1.0)
                answers = [r.ok.payload.to_string() for r in replies if r.ok]
            assert answers == ["rig: test"]
        finally:
            q.undeclare()


def test_a_refused_service_exits_instead_of_falling_back(
    deployment, start_router, start_service
) -> None:
    """A service whose client file the router refuses (no certificate) fails with a clear
    error; it does not start an unsecured embedded router in its place."""
    start_router("mtls-acl.json5")
    client = deployment.file("client-tls.json5")
    text = client.read_text()
    assert "timeout_ms: 5000" in text
    client.write_text(text.replace("timeout_ms: 5000", "timeout_ms: 1000"))  # fail fast
    recorder = start_service(
        "record", "--rig-id", RIG, "--out", str(deployment.out / "rec"), "--config", str(client)
    )
    assert recorder.proc.wait(timeout=20) == 2
    assert "cannot open a zenoh session (client config " in recorder.output
    assert "embedded" not in recorder.output


# ------------------------------------------------------------------ spoofed sensor data


@pytest.fixture(scope="module")
def short_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sec") / "field.mcap"
    generate(GenerateSettings("field", duration_s=4.0, seed=5, surface_hz=50.0), out)
    return out


def test_spoofed_surface_data_never_reaches_the_rig_services(
    deployment, start_router, start_rig_services, run_replay: Callable[..., str], short_log: Path
) -> None:
    """The rig box under mtls-acl.json5, each service with its role's client file: a replay
    with a valid certificate of the wrong role feeds nobody; the acquisition's is processed."""
    start_router("mtls-acl.json5")

    def role(name: str) -> list[str]:
        return ["--config", str(deployment.file(f"client-{name}.json5"))]

    rig_services = start_rig_services(RIG, role)
    twin, alerts, recorder = rig_services.twin, rig_services.alerts, rig_services.recorder
    # joined through the file's endpoint (no fallback to an embedded router)
    twin.wait_for("zenoh client config .*: ready")
    health: list[dict] = []
    with zenoh.open(role_client(deployment, "viewer")) as watcher:
        bit_states = Inbox(watcher, BIT_STATE)

        def estimates() -> list[dict]:
            """bit_state of surface samples (not the stale repeats while input is missing)"""
            return [m for m in map(json.loads, bit_states.got) if not m.get("stale")]

        health_of: dict[str, int] = {}  # health messages seen per service, every role's

        def on_health(s: zenoh.Sample) -> None:
            msg = json.loads(s.payload.to_bytes())
            health_of[msg["service"]] = health_of.get(msg["service"], 0) + 1
            if msg["service"] == "twin":
                health.append(msg)

        watcher.declare_subscriber(f"drill/{RIG}/health/*", on_health)

        def counters_now() -> dict:
            """Counters of a health message published after this call (one per second)."""
            seen = len(health)
            deadline = time.monotonic() + 5.0
            while len(health) <= seen:
                assert time.monotonic() < deadline, f"no new health of the twin: {health[-1:]}"
                time.sleep(0.1)
            return health[-1]["counters"]

        def replay_as(name: str, wait_s: str) -> str:
            return run_replay(
                short_log, RIG, deployment.endpoint(), *role(name), "--rate", "10",
                "--wait-subscriber", wait_s,
            )  # fmt: skip

        # the services' liveliness tokens reach a viewer (what ``twin status`` lists)
        alive = list(watcher.liveliness().get(f"drill/{RIG}/alive/*", timeout=3.0))
        assert sorted(str(r.ok.key_expr) for r in alive if r.ok) == [
            alive_key(RIG, "alerts"),
            alive_key(RIG, "recorder"),
            alive_key(RIG, "twin"),
        ]

        # valid certificate, valid messages, wrong role: the router drops every sample
        n_surface = read_log(short_log).counts()["surface"]
        sent = replay_as("viewer", "0.5")
        assert f"surface {n_surface}" in sent  # the spoofer did publish every sample
        spoofed = counters_now()
        assert spoofed.get("received_surface", 0) == 0, spoofed
        assert bit_states.got == []

        # positive control: the acquisition role's samples are all processed
        replay_as("acquisition", "10")
        deadline = time.monotonic() + 15.0
        while len(estimates()) < n_surface and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(estimates()) == n_surface
        assert counters_now()["received_surface"] == n_surface
        # every publishing role's health gets through its policy (what twin status shows);
        # the services publish theirs every second, the replay at its start and end
        deadline = time.monotonic() + 5.0
        while min(health_of.get(s, 0) for s in ("twin", "alerts", "recorder")) < 3:
            assert time.monotonic() < deadline, f"health per service: {health_of}"
            time.sleep(0.1)
        assert health_of.get("replay", 0) >= 1, health_of
    assert twin.stop() == 0
    assert alerts.stop() == 0
    assert recorder.stop() == 0
    # the alert node and the recorder got the acquisition's samples and the twin's output
    published = ast.literal_eval(twin.wait_for(r"twin run: stopped \((\{.*\})\)").group(1))
    n_downhole = read_log(short_log).counts()["downhole"]
    got = json.loads(alerts.wait_for(r"alerts service stopped: (\{.*\})").group(1))
    assert got["received"] == n_surface + n_downhole + published["published_bit_state"]
    recorded = recorder.wait_for(r"recorded \d+ messages \(([^)]*)\)").group(1)
    assert f"surface {n_surface}" in recorded.split(", ")
