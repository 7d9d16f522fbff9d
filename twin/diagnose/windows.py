"""Fit and validation windows: interleaved blocks of the analysis window.

The model runs free over the whole log either way; the blocks only decide which samples
enter the fit and which judge it. Interleaving keeps both windows spread over every
operating point of the log (a formation change late in the log, each WOB level), which a
single split in time would hand to one side only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.diagnose import DiagnosisError

N_BLOCKS = 8  # blocks per analysis window: 4 fit, 4 validation


@dataclass(frozen=True)
class Windows:
    t_start_s: float
    t_end_s: float
    n_blocks: int = N_BLOCKS

    @property
    def block_s(self) -> float:
        return (self.t_end_s - self.t_start_s) / self.n_blocks

    def _block(self, t: np.ndarray) -> np.ndarray:
        return np.floor((t - self.t_start_s) / self.block_s).astype(int)

    def inside(self, t: np.ndarray) -> np.ndarray:
        return (t >= self.t_start_s) & (t <= self.t_end_s)

    def fit(self, t: np.ndarray) -> np.ndarray:
        return self.inside(t) & (self._block(t) % 2 == 0)

    def validation(self, t: np.ndarray) -> np.ndarray:
        return self.inside(t) & (self._block(t) % 2 == 1)

    def blocks(self, kind: str) -> list[tuple[float, float]]:
        first = 0 if kind == "fit" else 1
        return [
            (self.t_start_s + i * self.block_s, self.t_start_s + (i + 1) * self.block_s)
            for i in range(first, self.n_blocks, 2)
        ]

    def to_dict(self) -> dict[str, object]:
        return {
            "analysis": [self.t_start_s, self.t_end_s],
            "fit": self.blocks("fit"),
            "validation": self.blocks("validation"),
        }


def parse_window(
    text: str | None,
    t_first_s: float,
    t_last_s: float,
    slack_s: float = 0.0,
    flag: str = "--window",
) -> tuple[float, float]:
    """``S:E`` in seconds of log time (either side may be empty) inside the readable data
    ``t_first_s..t_last_s``; a side reaching more than ``slack_s`` (a sample interval)
    beyond it is an error naming the readable span, a side within it is clipped."""
    if not text:
        return t_first_s, t_last_s
    start, sep, end = text.partition(":")
    if not sep:
        raise DiagnosisError(f"--window {text!r}: expected S:E (seconds, e.g. 10:50)")
    try:
        s = float(start) if start.strip() else t_first_s
        e = float(end) if end.strip() else t_last_s
    except ValueError:
        raise DiagnosisError(f"--window {text!r}: S and E must be numbers of seconds") from None
    if s < t_first_s - slack_s or e > t_last_s + slack_s:
        raise DiagnosisError(
            f"{flag} {text!r}: reaches beyond the readable data of the log, "
            f"t = {t_first_s:g} .. {t_last_s:g} s (what the file lost is said above)"
        )
    s, e = max(s, t_first_s), min(e, t_last_s)
    if not e > s:
        raise DiagnosisError(
            f"--window {text!r}: empty inside the log's {t_first_s:g}..{t_last_s:g} s"
        )
    return s, e
