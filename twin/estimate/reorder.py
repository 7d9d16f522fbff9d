"""The filter's reorder window: samples of asynchronous streams put back in time order.

A sample is held until every live stream has reached its time or it is
``reorder_window_s`` older than the newest sample (a stream whose newest sample is older
than that is not live: a silent stream holds nothing up).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from twin.estimate.intake import Sample


@dataclass(frozen=True)
class ReorderWindow:
    """The samples held, in time order, and the newest time each stream has reached."""

    pending: tuple[Sample, ...] = ()
    newest_s: Mapping[str, float] = field(default_factory=dict)

    def seen(self, s: Sample) -> ReorderWindow:
        """The window once ``s`` has arrived (whether it is held or not)."""
        newest = dict(self.newest_s)
        newest[s.stream] = max(newest.get(s.stream, -math.inf), s.t_s)
        return ReorderWindow(self.pending, newest)

    def hold(self, s: Sample) -> ReorderWindow:
        """The window holding ``s`` too (after ``seen``)."""
        i = bisect.bisect_right(self.pending, (s.t_s, s.stream), key=_order)
        return ReorderWindow((*self.pending[:i], s, *self.pending[i:]), self.newest_s)

    def release(self, window_s: float, flush: bool) -> tuple[ReorderWindow, Sample] | None:
        """The oldest sample the window lets go and the window without it, or None while
        it waits (``flush``: let everything go, end of the data)."""
        if not self.pending:
            return None
        head = self.pending[0]
        newest = max(self.newest_s.values())
        live = [t for t in self.newest_s.values() if t >= newest - window_s]
        if not (flush or head.t_s <= newest - window_s or all(t >= head.t_s for t in live)):
            return None
        return ReorderWindow(self.pending[1:], self.newest_s), head


def _order(s: Sample) -> tuple[float, str]:
    return s.t_s, s.stream
