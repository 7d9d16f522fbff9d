"""Sequence-number accounting of received streams, as every consumer of the data plane
keeps it (the recorder per key, the services per topic).

A publisher numbers the samples of each key from 0 (``replay.topics.encode_seq``). Per
stream the consumer keeps the last number and counts:

- ``gaps_<s>`` / ``missed_<s>``: a jump forward of ``n`` is one gap and ``n - 1`` samples
  missed on the way (a router restart, a congested link);
- ``missed_start_<s>``: a first number above 0, the samples sent before the consumer joined;
- ``seq_restarts_<s>``: a 0 after other numbers, a publisher that started again;
- ``reordered_<s>``: any other number at or below the last one (duplicated or late; the
  last number stays);
- ``unsequenced_<s>``: a sample without a number.
"""

from __future__ import annotations

import threading
from collections import Counter


class SequenceTracker:
    """Per-stream sequence accounting (see module doc); thread-safe, counters only grow."""

    def __init__(self) -> None:
        self._seen: dict[str, None] = {}  # every stream, in order of appearance
        self._last: dict[str, int] = {}
        self._counts: Counter[str] = Counter()
        self._lock = threading.Lock()

    def see(self, stream: str, seq: int | None) -> None:
        with self._lock:
            self._seen[stream] = None
            if seq is None:
                self._counts[f"unsequenced_{stream}"] += 1
                return
            last = self._last.get(stream)
            if last is None:
                if seq > 0:
                    self._counts[f"missed_start_{stream}"] += seq
            elif seq > last + 1:
                self._counts[f"gaps_{stream}"] += 1
                self._counts[f"missed_{stream}"] += seq - last - 1
            elif seq == 0:
                self._counts[f"seq_restarts_{stream}"] += 1
            elif seq <= last:
                self._counts[f"reordered_{stream}"] += 1
                return
            self._last[stream] = seq

    def last(self, stream: str) -> int | None:
        """The last number in order on ``stream`` (None before any)."""
        with self._lock:
            return self._last.get(stream)

    def streams(self) -> list[str]:
        """Every stream seen, with or without sequence numbers."""
        with self._lock:
            return list(self._seen)

    def count(self, name: str, stream: str) -> int:
        """One counter, e.g. ``count("missed", "surface")``."""
        with self._lock:
            return self._counts[f"{name}_{stream}"]

    def counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)
