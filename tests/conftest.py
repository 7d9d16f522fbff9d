"""Shared fixtures: ``twin`` services as real subprocesses and a Zenoh router on a random
free loopback port (multicast scouting off), all killed at teardown; and the opt-in record
of the figures an acceptance test measures (``record_result``)."""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Service:
    """A ``python -m twin ...`` subprocess whose output lines are collected as they come."""

    def __init__(self, args: list[str]) -> None:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.args = args
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "twin", *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        self.lines: list[str] = []
        self._new: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))
            self._new.put(line)
        self._new.put(None)

    @property
    def output(self) -> str:
        return "\n".join(self.lines)

    def wait_for(self, pattern: str, timeout_s: float = 20.0) -> re.Match[str]:
        """The first output line matching ``pattern`` (regex), waiting up to ``timeout_s``."""
        rx = re.compile(pattern)
        for line in list(self.lines):
            if m := rx.search(line):
                return m
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._new.get(timeout=left)
            except queue.Empty:
                break
            if line is None:
                break
            if m := rx.search(line):
                return m
        raise AssertionError(
            f"'twin {' '.join(self.args)}' printed no line matching {pattern!r} within "
            f"{timeout_s} s (exit code {self.proc.poll()}); output:\n{self.output}"
        )

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 15.0) -> int:
        """Send ``sig`` and wait for the exit code (killed if it does not exit in time)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(
                f"'twin {' '.join(self.args)}' did not exit {timeout_s} s after signal {sig}; "
                f"output:\n{self.output}"
            ) from None
        self._reader.join(timeout=5)
        return code

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
        self._reader.join(timeout=5)


@pytest.fixture
def start_service() -> Iterator[Callable[..., Service]]:
    """Start ``twin`` subcommands; optionally wait for a ready line. All are killed after."""
    started: list[Service] = []

    def start(*args: str, ready: str | None = None, timeout_s: float = 20.0) -> Service:
        svc = Service(list(args))
        started.append(svc)
        if ready is not None:
            svc.wait_for(ready, timeout_s)
        return svc

    yield start
    for svc in started:
        svc.kill()


@pytest.fixture
def zenoh_router(start_service: Callable[..., Service]) -> str:
    """Endpoint of a ``twin router`` listening on a free loopback port."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    start_service("router", "--listen", endpoint, ready="listening on")
    return endpoint


@pytest.fixture
def closed_endpoint() -> str:
    """A loopback endpoint nothing listens on."""
    return f"tcp/127.0.0.1:{free_port()}"


def _run_replay(log: object, rig: str, endpoint: str, *extra: str, timeout_s: float = 60.0) -> str:
    """Run ``twin replay`` of ``log`` to its end through the router at ``endpoint``, waiting
    up to 10 s for subscribers; fail the test on a non-zero exit; return what it printed."""
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "twin",
            "replay",
            str(log),
            "--rig-id",
            rig,
            "--connect",
            endpoint,
            "--no-progress",
            "--wait-subscriber",
            "10",
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout + done.stderr


@pytest.fixture
def run_replay() -> Callable[..., str]:
    """``run_replay(log, rig_id, endpoint, *args, timeout_s=60)``: a replay run to its end."""
    return _run_replay


# Set by docs/results/make_results.py; unset, ``record_result`` does nothing.
RESULTS_ENV = "DRILL_TWIN_RESULTS"


@pytest.fixture
def record_result(request: pytest.FixtureRequest) -> Callable[..., None]:
    """``record_result(name, **figures)``: when ``$DRILL_TWIN_RESULTS`` names a directory,
    append the figures the test measured (and the test's id) as one row of the JSON list
    ``<dir>/<name>.json``, the source of the docs' tables of measured figures."""
    root = os.environ.get(RESULTS_ENV)

    def record(name: str, **figures: Any) -> None:
        if not root:
            return
        path = Path(root) / f"{name}.json"
        rows = json.loads(path.read_text()) if path.exists() else []
        rows.append({"test": request.node.name, **figures})
        # numpy scalars become plain floats
        path.write_text(json.dumps(rows, indent=1, default=float) + "\n")

    return record
