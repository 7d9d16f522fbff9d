"""The child processes of ``twin up``: started, awaited until they serve, stopped.

A child is awaited on what it does on the network, never on what it prints: the router
until a client session to it opens, a service until its liveliness token
(``drill/R/alive/<service>``) is seen (``replay.service.wait_alive``). A child that exits
first, or does not come up within the timeout, is an ``UpError`` naming it, with the tail
of its output.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import IO

import zenoh

from replay import TransportError
from replay.service import ServiceTimeout, wait_alive
from replay.topics import alive_key
from replay.zenoh_io import ZenohSettings, open_when_up
from twin.up.settings import UpError

PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    # In the child between fork and exec: SIGTERM when the parent goes, however it goes.
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class Child:
    """One ``python -m twin`` process; its output goes to a log file and is kept."""

    def __init__(self, name: str, args: list[str], log_dir: Path) -> None:
        self.name = name
        self.args = args
        self.log_path = log_dir / f"{name}.log"
        self.lines: list[str] = []
        self._file: IO[str] = self.log_path.open("w", encoding="utf-8")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "twin", *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
            process_group=0,
            preexec_fn=_die_with_parent if sys.platform == "linux" else None,
        )
        self._reader = threading.Thread(target=self._read, name=f"read-{name}", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._file.write(line)
            self._file.flush()
            self.lines.append(line.rstrip("\n"))

    def tail(self, n: int = 15) -> str:
        return "\n".join(f"    {line}" for line in self.lines[-n:])

    def failure(self, what: str) -> str:
        """``what`` happened to this child, with its output."""
        return f"{self.name} {what}; its output ({self.log_path}):\n{self.tail()}"

    def exited(self) -> int | None:
        """The exit code once the process has exited (its output all read), else None."""
        code = self.proc.poll()
        if code is not None:
            self._reader.join(timeout=5)
        return code

    def stop(self, timeout_s: float) -> int:
        """SIGTERM and wait up to ``timeout_s``; SIGKILL after (reported as a failure)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            code = -signal.SIGKILL
        self._close()
        return code

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
        self._close()

    def _close(self) -> None:
        self._reader.join(timeout=5)
        if not self._file.closed:
            self._file.close()


def _check_starting(children: Mapping[str, Child], abort: threading.Event) -> None:
    """Raise when a stop is asked for or a child exited before it was up."""
    for child in children.values():
        if abort.is_set():
            raise UpError(f"stopped while {child.name} was starting")
        code = child.exited()
        if code is not None:
            raise UpError(child.failure(f"exited (code {code}) before it was ready"))


def wait_router(
    router: Child, endpoint: str, timeout_s: float, abort: threading.Event
) -> zenoh.Session:
    """A client session to the router once it listens."""
    try:
        return open_when_up(
            ZenohSettings("client", connect=(endpoint,)),
            timeout_s,
            lambda: _check_starting({router.name: router}, abort),
        )
    except TransportError as err:
        raise UpError(router.failure(f"did not come up within {timeout_s:g} s ({err})")) from err


def wait_services(
    session: zenoh.Session,
    rig_id: str,
    children: Mapping[str, Child],
    timeout_s: float,
    abort: threading.Event,
) -> None:
    """Wait until each service (service name -> its child) holds its liveliness token."""
    try:
        wait_alive(
            session, rig_id, list(children), timeout_s, lambda: _check_starting(children, abort)
        )
    except ServiceTimeout as err:
        raise UpError(
            "\n".join(
                children[s].failure(
                    f"did not come up within {timeout_s:g} s "
                    f"(no liveliness token {alive_key(rig_id, s)})"
                )
                for s in err.missing
            )
        ) from err
