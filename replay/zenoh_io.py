"""Zenoh sessions of the data plane: configuration, opening, and a stop signal for services.

Services are clients of a router (``twin router``); without ``--connect`` a service joins
a router on the default loopback endpoint if one answers and otherwise runs an embedded
router listening there, so two services started without options still find each other.
With ``--config`` and no ``--connect`` the endpoints are the config file's, and a refused
connection is an error: a secured client never falls back to an unsecured embedded router.
Multicast scouting is off: endpoints are always explicit. A client whose router went away
tries again every ``RECONNECT_RETRY`` period (unless its config file sets ``connect/retry``):
Zenoh's own back-off (1 s doubling up to 4 s) let a client come back up to 4 s after its
router did. ``RouterLink`` tells a session's users when it is cut off from its router.
"""

from __future__ import annotations

import json
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

import zenoh

from replay import TransportError
from replay.topics import ZENOH_ENCODING

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
MODES = ("client", "peer", "router")
RETRY_S = 0.2
# 100 ms doubling up to 500 ms: back within half a second of a router restart, at the cost
# of two connection attempts a second against a router that is down.
RECONNECT_RETRY = "{period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2}"


@dataclass(frozen=True)
class ZenohSettings:
    """How a service joins Zenoh: mode, endpoints, and an optional JSON5 config file."""

    mode: str = "client"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: str | None = None

    def config(self) -> zenoh.Config:
        if self.mode not in MODES:
            raise TransportError(f"zenoh mode {self.mode!r} is not one of {', '.join(MODES)}")
        try:
            if self.config_file:
                cfg = zenoh.Config.from_file(self.config_file)
            else:
                cfg = zenoh.Config()
                cfg.insert_json5("scouting/multicast/enabled", "false")
            cfg.insert_json5("mode", json.dumps(self.mode))
            if self.connect:
                cfg.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
            if self.listen:
                cfg.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
            if json.loads(cfg.get_json("connect/retry")) is None:
                cfg.insert_json5("connect/retry", RECONNECT_RETRY)
        except (zenoh.ZError, ValueError) as err:
            where = self.config_file or "zenoh settings"
            raise TransportError(f"{where}: bad zenoh configuration: {err}") from err
        return cfg

    def describe(self) -> str:
        parts = [self.mode]
        if self.connect:
            parts.append("connect " + ",".join(self.connect))
        if self.listen:
            parts.append("listen " + ",".join(self.listen))
        if self.config_file:
            parts.append("config " + self.config_file)
        return " ".join(parts)


def open_session(settings: ZenohSettings) -> zenoh.Session:
    try:
        return zenoh.open(settings.config())
    except zenoh.ZError as err:
        raise TransportError(f"cannot open a zenoh session ({settings.describe()}): {err}") from err


def open_when_up(
    settings: ZenohSettings, timeout_s: float, check: Callable[[], None] | None = None
) -> zenoh.Session:
    """A session to a router that may still be starting, tried every ``RETRY_S`` until
    ``timeout_s``; ``check`` is called before each try (it raises to give up)."""
    deadline = time.monotonic() + timeout_s
    while True:
        if check is not None:
            check()
        try:
            return open_session(settings)
        except TransportError:
            if time.monotonic() > deadline:
                raise
            time.sleep(RETRY_S)


def service_settings(
    connect: Sequence[str] | None, config_file: str | Path | None = None
) -> ZenohSettings:
    """Client of the given endpoints; with none, the config file's, else the default one."""
    cfg = str(config_file) if config_file else None
    if connect:
        return ZenohSettings("client", connect=tuple(connect), config_file=cfg)
    if cfg:
        return ZenohSettings("client", config_file=cfg)
    return ZenohSettings("client", connect=(DEFAULT_ENDPOINT,))


def open_service_session(
    connect: Sequence[str] | None, config_file: str | Path | None = None
) -> tuple[zenoh.Session, str]:
    """A session for a service, and a line saying how it joined."""
    settings = service_settings(connect, config_file)
    try:
        return open_session(settings), f"zenoh {settings.describe()}"
    except TransportError:
        if connect or config_file:
            raise
    embedded = ZenohSettings("router", listen=(DEFAULT_ENDPOINT,))
    return open_session(embedded), f"zenoh embedded router, listen {DEFAULT_ENDPOINT}"


class RouterLink:
    """Whether a session reaches a router now, and its outages so far (transport events).

    A ``put`` on a client cut off from its router succeeds and goes nowhere: this is how
    its user knows. A session that is itself the router (embedded) is never cut off."""

    def __init__(self, session: zenoh.Session) -> None:
        self._lock = threading.Lock()
        # seeded here: the listener's history of open transports may come a moment later
        self._routers = {str(zid) for zid in session.info.routers_zid()}
        self._lost_at: float | None = None
        self._outages: list[float] = []
        self.client = bool(self._routers)
        self._listener = session.info.declare_transport_events_listener(self._event, history=True)

    def _event(self, event: zenoh.TransportEvent) -> None:
        if event.transport.whatami != zenoh.WhatAmI.ROUTER:
            return
        with self._lock:
            was = bool(self._routers)
            if event.kind == zenoh.SampleKind.PUT:
                self._routers.add(str(event.transport.zid))
            else:
                self._routers.discard(str(event.transport.zid))
            now = bool(self._routers)
            if was and not now:
                self._lost_at = time.monotonic()
            elif now and not was and self._lost_at is not None:
                self._outages.append(time.monotonic() - self._lost_at)
                self._lost_at = None

    @property
    def connected(self) -> bool:
        return not self.client or bool(self._routers)

    def outages(self) -> list[float]:
        """How long each loss of the router lasted, s (the one going on: so far)."""
        with self._lock:
            ongoing = [] if self._lost_at is None else [time.monotonic() - self._lost_at]
            return [*self._outages, *ongoing]

    def close(self) -> None:
        self._listener.undeclare()


def free_endpoint() -> str:
    """A TCP endpoint on loopback whose port was free a moment ago (for a router)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def json_encoding(schema: str) -> zenoh.Encoding:
    return zenoh.Encoding(ZENOH_ENCODING).with_schema(schema)


@contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An event set by SIGTERM or SIGINT while the block runs (main thread only).

    The handler only notes the signal; a watcher thread sets the event. A handler that set
    it itself could deadlock: signals come in bursts (a parent's death signals its
    children once per exiting thread), and a second handler run, between two bytecodes of
    the first, would wait for the event's lock the first one holds."""
    stop = threading.Event()
    finished = threading.Event()
    received: list[int] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        received.append(signum)  # takes no lock

    def watch() -> None:
        while not finished.wait(0.05):
            if received:
                stop.set()
                return

    previous = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGINT)}
    watcher = threading.Thread(target=watch, name="stop-on-signals", daemon=True)
    watcher.start()
    try:
        yield stop
    finally:
        finished.set()
        for s, h in previous.items():
            signal.signal(s, h)
