"""systemd notification (sd_notify, ``replay.systemd``) over a real unix datagram socket."""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

import pytest

from replay.systemd import SystemdNotifier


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
