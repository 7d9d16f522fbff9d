"""The gap rule shared by every consumer that steps over time (estimator, alert node,
diagnosis): a pause in the data longer than ``gap_bound_s`` is a restart, never a walk
through the pause.

A stick-slip cycle lasts a little longer than the period of the string's first top-fixed
torsional mode: seed 000_51bd42a042b0634d Sect. 3 gives a first mode of 0.17 Hz and, for
fully developed stick-slip, a first spectral peak "around 0.13 Hz, a little lower than the
first natural frequency" (``STICK_SLIP_PER_MODE_PERIOD`` = 0.17 / 0.13). After
``GAP_PERIODS`` such cycles without data the string's state carries nothing over that a
model could predict (the phase of the cycle is lost), so a consumer starts over. The floor
``GAP_FLOOR_S`` keeps a slow field log (1 Hz) or a short lab string (a cycle well under a
second) from calling a few missing samples a gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from replay import codec

GAP_PERIODS = 3.0
STICK_SLIP_PER_MODE_PERIOD = 0.17 / 0.13
GAP_FLOOR_S = 10.0


def gap_bound_s(stick_slip_period_s: float | None) -> float:
    """The longest pause (s) that is not a gap, for a stick-slip period (None: unknown)."""
    if stick_slip_period_s is None or not math.isfinite(stick_slip_period_s):
        return GAP_FLOOR_S
    return max(GAP_FLOOR_S, GAP_PERIODS * stick_slip_period_s)


def stick_slip_period_s(first_mode_hz: float) -> float:
    """The stick-slip period (s) of a string whose first top-fixed mode is
    ``first_mode_hz`` (> 0): ``STICK_SLIP_PER_MODE_PERIOD`` periods of that mode."""
    return STICK_SLIP_PER_MODE_PERIOD / first_mode_hz


def string_gap_bound_s(first_mode_hz: float) -> float:
    """The gap bound of a string whose first top-fixed mode is ``first_mode_hz`` (0: none,
    the floor): ``GAP_PERIODS`` of the stick-slip period it shows."""
    if not first_mode_hz > 0:
        return gap_bound_s(None)
    return gap_bound_s(stick_slip_period_s(first_mode_hz))


@dataclass(frozen=True)
class Gap:
    """A pause in the data: the last sample time before it and the first after (ns)."""

    from_ns: int
    to_ns: int

    @property
    def duration_s(self) -> float:
        return (self.to_ns - self.from_ns) * 1e-9

    def to_dict(self, t0_ns: int) -> dict[str, Any]:
        """Times in s from ``t0_ns`` (the log's start); a backward step has a negative
        duration."""
        return {
            "from_s": (self.from_ns - t0_ns) * 1e-9,
            "to_s": (self.to_ns - t0_ns) * 1e-9,
            "duration_s": self.duration_s,
        }

    def describe(self, t0_ns: int | None = None) -> str:
        """One line: times in s from ``t0_ns``, or the stamps themselves (a live stream)."""
        if t0_ns is None:
            span = f"t_ns {self.from_ns} to {self.to_ns}"
        else:
            d = self.to_dict(t0_ns)
            span = f"t = {d['from_s']:.3f} s to {d['to_s']:.3f} s"
        what = "no data" if self.duration_s >= 0 else "the clock stepped back"
        return f"gap: {what} from {span} ({abs(self.duration_s):.1f} s): restarted"


GAPS_KEPT = 20  # recent gaps a long-lived consumer keeps for its reports


def kept(gaps: tuple[Gap, ...], gap: Gap) -> tuple[Gap, ...]:
    """``gaps`` with ``gap`` added, the most recent ``GAPS_KEPT`` only."""
    return (*gaps, gap)[-GAPS_KEPT:]


class ClockStepDecoder:
    """A ``replay.codec.Decoder`` whose stream starts over when its source's clock steps
    back by more than ``bound_s``: a smaller step makes ``backwards`` rejects until the
    stream passes its last accepted time (at most ``bound_s`` of data), a larger one is a
    reset of the source's clock, for which rejecting would lose as much data as the step.
    The sample that shows such a step is counted among the ``backwards`` rejects, then
    accepted; ``steps_back`` counts the steps."""

    def __init__(self, decoder: codec.Decoder, bound_s: float) -> None:
        self.decoder = decoder
        self.bound_ns = bound_s * 1e9
        self.steps_back = 0
        self._last_ns: dict[str, int] = {}

    def decode(self, topic: str, data: bytes | str) -> codec.Message | codec.Reject:
        msg = self.decoder.decode(topic, data)
        backwards = isinstance(msg, codec.Reject) and msg.reason == codec.BACKWARDS
        if backwards and self._reset(topic, data):
            msg = self.decoder.decode(topic, data)
        if isinstance(msg, codec.Message):
            self._last_ns[topic] = msg.t_ns
        return msg

    def _reset(self, topic: str, data: bytes | str) -> bool:
        """Whether a ``backwards`` sample shows a reset of the clock (its stream restarted);
        parsed again only then, so the accepted path costs what it did."""
        parsed = codec.parse(topic, data)
        last = self._last_ns.get(topic)
        if not isinstance(parsed, codec.Message) or last is None:
            return False
        if last - parsed.t_ns <= self.bound_ns:
            return False
        self.decoder.restart(topic)
        self.steps_back += 1
        return True
