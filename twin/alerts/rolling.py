"""A rolling window of time-stamped samples kept as immutable chunks.

A push adds one row to a short pending tuple; ``seal`` turns the pending rows into a
read-only array chunk and drops chunks that lie wholly before the window. A step therefore
copies a few references, never the whole window. Sealed rows join the last chunk until it
holds ``BLOCK_ROWS``: a window read (``since``) then joins a few blocks, not one small chunk
per seal (a 30 s window sealed every 0.1 s would be 300 of them).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

BLOCK_ROWS = 256


@dataclass(frozen=True)
class Rolling:
    width: int  # values per row, time excluded
    chunks: tuple[np.ndarray, ...] = ()  # (n, 1 + width): time (s) then the values
    ends: tuple[float, ...] = ()  # last time of each chunk
    pending: tuple[tuple[float, ...], ...] = ()

    def push(self, t_s: float, *values: float) -> Rolling:
        return Rolling(self.width, self.chunks, self.ends, (*self.pending, (t_s, *values)))

    def seal(self, keep_from_s: float) -> Rolling:
        """Pending rows into a chunk; chunks ending before ``keep_from_s`` dropped."""
        chunks, ends = self.chunks, self.ends
        if self.pending:
            rows = np.array(self.pending, dtype=float)
            if chunks and chunks[-1].shape[0] < BLOCK_ROWS:
                rows = np.concatenate((chunks[-1], rows))
                chunks, ends = chunks[:-1], ends[:-1]
            rows.setflags(write=False)
            chunks, ends = (*chunks, rows), (*ends, float(rows[-1, 0]))
        i = min(bisect.bisect_left(ends, keep_from_s), max(0, len(ends) - 1))
        return Rolling(self.width, chunks[i:], ends[i:], ())

    def since(self, t_min_s: float) -> np.ndarray:
        """Rows with time >= ``t_min_s`` as an (n, 1 + width) array (pending rows included)."""
        parts = list(self.chunks[bisect.bisect_left(self.ends, t_min_s) :])
        if self.pending:
            parts.append(np.array(self.pending, dtype=float))
        if not parts:
            return np.empty((0, 1 + self.width))
        rows = np.concatenate(parts) if len(parts) > 1 else parts[0]
        return rows[rows[:, 0] >= t_min_s] if rows[0, 0] < t_min_s else rows
