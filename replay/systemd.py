"""systemd notification of a long-lived service (run by ``replay.service``).

systemd (``sd_notify(3)``): when ``NOTIFY_SOCKET`` is set, a service sends ``READY=1``
once it serves, ``WATCHDOG=1`` from its worker loop (so a stuck worker misses the
``WatchdogSec`` deadline and systemd restarts it) and ``STOPPING=1`` when it shuts down.
The protocol is one datagram ``NAME=VALUE`` per line on a unix datagram socket; a name
starting with ``@`` is in the abstract namespace. Without ``NOTIFY_SOCKET`` nothing is sent.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from collections.abc import Mapping


class SystemdNotifier:
    """``sd_notify`` over a unix datagram socket; WATCHDOG=1 sent at most every half period."""

    def __init__(self, address: str | None, watchdog_usec: int | None = None) -> None:
        self.address = address
        # Half the watchdog period, as sd_watchdog_enabled(3) advises; 1 s without one.
        self.watchdog_every_s = watchdog_usec / 2e6 if watchdog_usec else 1.0
        self._last_watchdog = -float("inf")
        self._lock = threading.Lock()
        self.errors = 0  # datagrams that could not be sent (counted, never fatal)

    @classmethod
    def from_env(cls, env: Mapping[str, str] = os.environ) -> SystemdNotifier:
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        mine = not pid or pid == str(os.getpid())
        return cls(
            env.get("NOTIFY_SOCKET") or None,
            int(usec) if usec.isdigit() and int(usec) > 0 and mine else None,
        )

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def notify(self, *assignments: str) -> bool:
        """Send the assignments; False (and counted) when the socket cannot be reached: a
        lost notification must not stop the service (systemd then acts on its own timers)."""
        if self.address is None:
            return False
        target = "\0" + self.address[1:] if self.address.startswith("@") else self.address
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
                # never wait: a receiver that does not read would stall the worker loop
                s.setblocking(False)
                s.sendto("\n".join(assignments).encode(), target)
        except OSError:  # BlockingIOError when the receiver's queue is full
            with self._lock:
                self.errors += 1
            return False
        return True

    def ready(self, status: str = "") -> None:
        self.notify("READY=1", *((f"STATUS={status}",) if status else ()))

    def watchdog(self) -> None:
        now = time.monotonic()
        with self._lock:
            if now - self._last_watchdog < self.watchdog_every_s:
                return
            self._last_watchdog = now
        self.notify("WATCHDOG=1")

    def stopping(self) -> None:
        self.notify("STOPPING=1")
