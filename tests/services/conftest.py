"""Helpers of the service fault tests: the rig-side services as subprocesses and a listening
client that keeps every sample it gets (receive time, payload, sequence number)."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from replay.topics import decode_seq, key
from replay.zenoh_io import ZenohSettings, open_session
from twin.data import model_path, rig_path

TWIN_READY = "ready"
ALERTS_READY = "alerts service ready"
RECORD_READY = "recording drill/"


@dataclass(frozen=True)
class Got:
    recv_s: float  # time.monotonic() at receipt
    payload: bytes
    seq: int | None

    def json(self) -> Any:
        return json.loads(self.payload)


class Listener:
    """A client session subscribed to some keys of a rig, keeping what arrives per name."""

    def __init__(
        self,
        endpoint: str,
        keys: dict[str, str],
        on_sample: Callable[[str, zenoh.Sample], None] | None = None,
    ) -> None:
        self.session = open_session(ZenohSettings("client", connect=(endpoint,)))
        self.got: dict[str, list[Got]] = {name: [] for name in keys}
        self._lock = threading.Lock()
        self._subs = [
            self.session.declare_subscriber(k, self._callback(name)) for name, k in keys.items()
        ]

    def _callback(self, name: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            att = sample.attachment
            item = Got(
                time.monotonic(),
                sample.payload.to_bytes(),
                decode_seq(None if att is None else att.to_bytes()),
            )
            with self._lock:
                self.got[name].append(item)

        return on_sample

    def items(self, name: str) -> list[Got]:
        with self._lock:
            return list(self.got[name])

    def last_json(self, name: str) -> Any:
        items = self.items(name)
        return items[-1].json() if items else None

    def wait(self, what: str, pred: Callable[[], bool], timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not pred():
            if time.monotonic() > deadline:
                last = {name: self.last_json(name) for name in self.got if "bit_state" not in name}
                raise AssertionError(
                    f"timed out after {timeout_s} s waiting for {what}; last health: {last}"
                )
            time.sleep(0.05)

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self.session.close()


class Fleet:
    """The rig-side services as subprocesses (``start_service``) and listening clients;
    everything started is stopped at teardown."""

    def __init__(self, start_service: Callable[..., Any]) -> None:
        self._start = start_service
        self.listeners: list[Listener] = []

    def router(self, endpoint: str, *extra: str) -> Any:
        return self._start("router", "--listen", endpoint, *extra, ready="listening on")

    def twin(self, rig_id: str, endpoint: str, *extra: str, ready: bool = True) -> Any:
        return self._start(
            "run",
            "--rig",
            str(rig_path("field-5200m")),
            "--model",
            str(model_path("field-model1")),
            "--rig-id",
            rig_id,
            "--connect",
            endpoint,
            *extra,
            ready=TWIN_READY if ready else None,
        )

    def alerts(self, rig_id: str, endpoint: str) -> Any:
        return self._start("alerts", "--rig-id", rig_id, "--connect", endpoint, ready=ALERTS_READY)

    def record(self, rig_id: str, endpoint: str, out: Path) -> Any:
        return self._start(
            "record",
            "--rig-id",
            rig_id,
            "--out",
            str(out),
            "--connect",
            endpoint,
            ready=RECORD_READY,
        )

    def replay(self, log: Path, rig_id: str, endpoint: str, rate: str, *extra: str) -> Any:
        return self._start(
            "replay",
            str(log),
            "--rig-id",
            rig_id,
            "--connect",
            endpoint,
            "--rate",
            rate,
            "--no-progress",
            "--wait-subscriber",
            "10",
            *extra,
        )

    def listen(self, endpoint: str, keys: dict[str, str]) -> Listener:
        lst = Listener(endpoint, keys)
        self.listeners.append(lst)
        return lst

    @staticmethod
    def keys(rig_id: str) -> dict[str, str]:
        """bit_state and the health of the twin, the alert node and the replay."""
        return {
            "bit_state": key(rig_id, "bit_state"),
            "twin": key(rig_id, "health", service="twin"),
            "alerts": key(rig_id, "health", service="alerts"),
            "replay": key(rig_id, "health", service="replay"),
        }

    @staticmethod
    def counters(health: Any) -> dict[str, int]:
        return dict(health["counters"]) if health else {}


@pytest.fixture
def fleet(start_service: Callable[..., Any]) -> Iterator[Fleet]:
    f = Fleet(start_service)
    yield f
    for lst in f.listeners:
        lst.close()
