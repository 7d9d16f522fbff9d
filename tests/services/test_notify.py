"""systemd notification (sd_notify) of the services, over a real unix datagram socket."""

from __future__ import annotations

import contextlib
import os
import socket
import threading
import time
from pathlib import Path

import pytest

from twin.services.scaffold import SystemdNotifier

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


def test_notifier_is_silent_without_socket_and_counts_an_unreachable_one(tmp_path: Path) -> None:
    assert not SystemdNotifier.from_env({}).notify("READY=1")
    gone = SystemdNotifier(str(tmp_path / "nothing.sock"))
    assert not gone.notify("READY=1") and gone.errors == 1
    # the abstract namespace (@name), as systemd may hand out
    name = f"@drill-twin-test-{os.getpid()}"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
        s.bind("\0" + name[1:])
        n = SystemdNotifier.from_env({"NOTIFY_SOCKET": name, "WATCHDOG_USEC": "2000000"})
        assert n.watchdog_every_s == 1.0
        n.watchdog()
        n.watchdog()  # within half the period: not sent again
        s.settimeout(1.0)
        assert s.recv(100) == b"WATCHDOG=1"
        s.settimeout(0.2)
        with pytest.raises(TimeoutError):
            s.recv(100)
    # another process's watchdog (WATCHDOG_PID) is not ours
    other = SystemdNotifier.from_env(
        {"NOTIFY_SOCKET": name, "WATCHDOG_USEC": "5", "WATCHDOG_PID": "1"}
    )
    assert other.watchdog_every_s == 1.0


def test_a_receiver_that_does_not_read_never_blocks_the_sender(tmp_path: Path) -> None:
    path = tmp_path / "full.sock"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
        s.bind(str(path))  # bound, never read: its queue fills
        n = SystemdNotifier(str(path))
        t0 = time.monotonic()
        sent = sum(n.notify("WATCHDOG=1") for _ in range(2000))
        assert time.monotonic() - t0 < 5.0
    assert sent > 0 and n.errors == 2000 - sent > 0
