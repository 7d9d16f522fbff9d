"""The services notify systemd (sd_notify) over a real unix datagram socket."""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from pathlib import Path

import pytest

WATCHDOG_USEC = 400_000  # a keep-alive every 0.2 s


class NotifySocket:
    """The receiving end of ``NOTIFY_SOCKET``: what a service sent, datagram by datagram,
    read all the time as systemd does (a receiver that stops reading fills the queue and
    the sender's notifications are dropped)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.sock.settimeout(0.1)
        self.got: list[str] = []
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while not self._closed.is_set():
            with contextlib.suppress(TimeoutError, OSError):
                data = self.sock.recv(4096).decode()
                with self._lock:
                    self.got.append(data)

    def count(self, assignment: str) -> int:
        with self._lock:
            return sum(assignment in d.splitlines() for d in self.got)

    def wait(self, assignment: str, count: int = 1, timeout_s: float = 20.0) -> list[str]:
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:
                got = list(self.got)
            if sum(assignment in d.splitlines() for d in got) >= count:
                return got
            if time.monotonic() > deadline:
                raise AssertionError(f"{count} x {assignment} not received: {got}")
            time.sleep(0.02)

    def close(self) -> None:
        self._closed.set()
        self._reader.join(timeout=2)
        self.sock.close()


def test_services_notify_ready_watchdog_and_stopping(
    start_service, zenoh_router: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from twin.data import model_path, rig_path

    rig = "notify"
    commands = {
        "twin": [
            "run",
            "--rig",
            str(rig_path("field-5200m")),
            "--model",
            str(model_path("field-model1")),
        ],
        "alerts": ["alerts"],
        "record": ["record", "--out", str(tmp_path / "rec")],
    }
    sockets, services = {}, {}
    for name, args in commands.items():
        sockets[name] = NotifySocket(tmp_path / f"{name}.sock")
        monkeypatch.setenv("NOTIFY_SOCKET", str(sockets[name].path))
        monkeypatch.setenv("WATCHDOG_USEC", str(WATCHDOG_USEC))
        services[name] = start_service(*args, "--rig-id", rig, "--connect", zenoh_router)
    try:
        for sock in sockets.values():
            got = sock.wait("READY=1")
            assert any(line.startswith("STATUS=") for d in got for line in d.splitlines())
        for name in ("twin", "alerts", "record"):  # the worker loops keep the watchdog fed
            t0, seen = time.monotonic(), sockets[name].count("WATCHDOG=1")
            sockets[name].wait("WATCHDOG=1", count=seen + 3, timeout_s=5)
            assert time.monotonic() - t0 < 2.0, f"{name}: watchdog keep-alive too slow"
        for name, svc in services.items():
            assert svc.stop() == 0, svc.output
            sockets[name].wait("STOPPING=1", timeout_s=5)
    finally:
        for sock in sockets.values():
            sock.close()
