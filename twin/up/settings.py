"""What one run of ``twin up`` is asked to do, and its error."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from replay.player import parse_rate
from replay.topics import check_rig_id
from twin.errors import TwinError


class UpError(TwinError):
    """A service of ``twin up`` failed to start, died, or left no usable recording."""


@dataclass(frozen=True)
class UpSettings:
    out_dir: Path
    log: Path | None = None  # None: the generated demo log
    rate: str = "10"
    duration_s: float | None = None  # generated log length; with a log, the replay's end
    rig_id: str = "demo"
    seed: int = 0
    rig: str | None = None  # default: the log's scenario's (or its rig record)
    model: str | None = None  # default: the log's scenario's
    effects: str | None = None  # diagnosis candidates (default: all)
    live: bool | None = None  # terminal view; None: when stdout is a terminal
    report: bool = True
    ready_timeout_s: float = 60.0
    stop_timeout_s: float = 15.0

    def __post_init__(self) -> None:
        parse_rate(self.rate)
        check_rig_id(self.rig_id)
        if self.duration_s is not None and not self.duration_s > 0:
            raise UpError(f"--duration must be > 0 s, got {self.duration_s!r}")
