"""What a service's Zenoh callbacks hand to its worker: a queue taken in batches.

A callback only puts (and returns at once); the worker takes up to a batch at a time and,
when nothing is there, sleeps a short while instead of waiting to be woken. At thousands
of samples a second a worker woken by each sample costs a thread switch per sample; a
short sleep costs one wake-up, and a service that reacts every 0.1 s of data (alerts) or
keeps no latency at all (the recorder) loses nothing by it. A service that answers each
sample at once (the twin) asks to be woken (``wake``): an idle ``take`` then returns as soon
as an item arrives, and ``idle_s`` only bounds the wait.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Generic, TypeVar

from replay import ReplayError

T = TypeVar("T")

BATCH = 256
IDLE_S = 0.01


class Inbox(Generic[T]):
    """Items in arrival order, from any thread; bounded (the oldest dropped and counted
    when full) or, with ``maxlen`` None, unbounded."""

    def __init__(
        self,
        maxlen: int | None = None,
        batch: int = BATCH,
        idle_s: float = IDLE_S,
        wake: bool = False,
    ) -> None:
        if maxlen is not None and maxlen < 1:
            raise ReplayError(f"an inbox holds at least one item, got maxlen {maxlen!r}")
        if batch < 1:
            raise ReplayError(f"a batch is at least one item, got {batch!r}")
        self._items: collections.deque[T] = collections.deque(maxlen=maxlen)
        self._lock = threading.Lock()
        self._batch = batch
        self._idle_s = idle_s
        self.dropped = 0  # oldest items pushed out by newer ones
        self._wake = threading.Event() if wake else None

    def __len__(self) -> int:
        return len(self._items)

    def put(self, item: T) -> None:
        with self._lock:
            if len(self._items) == self._items.maxlen:
                self.dropped += 1
            self._items.append(item)
        if self._wake is not None:
            self._wake.set()

    def take(self, wait: bool = True) -> list[T]:
        """Up to a batch of items, oldest first; when there are none, an empty list after
        the idle sleep or the first put, whichever comes first (``wait``), or at once."""
        with self._lock:
            q = self._items
            items = [q.popleft() for _ in range(min(len(q), self._batch))]
        if not items and wait:
            if self._wake is None:
                time.sleep(self._idle_s)
            else:
                # cleared after the wait: a put meanwhile leaves its item for the next take
                self._wake.wait(self._idle_s)
                self._wake.clear()
        return items
