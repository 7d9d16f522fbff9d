"""Importers of external logs into the project's MCAP format.

Every candidate sample goes through the validating decoder: accepted samples are written,
rejected ones are counted by topic and reason (plus the importer's own reasons such as a
cell that is not a number), and flagged samples (kept, with a quality flag) are counted by
flag, so an import never loses rows silently.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from replay import ImporterError, ReplayError, channels, codec, quantities
from replay.codec import Decoder, Message
from replay.mcaplog import LogWriter
from replay.quantities import unit_of as field_unit  # noqa: F401 (re-exported)

BAD_CELL = "bad_cell"  # a cell that is not a number
BAD_TIME = "bad_time"  # a row whose time cell is empty or not a number
OUT_OF_RANGE = "out_of_range"  # a value beyond its channel's plausible range
# Row markers ("", reason): a row that yields no sample, counted by reason.
EMPTY_ROW = ("", "empty_row")  # a row that holds no sample at all
SHORT_ROW = ("", "too few fields")  # a ragged row: its cells cannot be matched to columns
LONG_ROW = ("", "too many fields")
# Stick-slip periods run from a fraction of a second (lab rigs, seed 003) to tens of
# seconds (a 5 km string, seed 000: about 10 s).
STICK_SLIP_PERIOD_S = (0.05, 120.0)
TIME_UNITS = ("s", "ms", "us", "min")


def convert(value: Any, unit: str, target: str, where: str) -> Any:
    """Unit conversion of an import; a bad unit is an ImporterError naming ``where``."""
    try:
        return quantities.convert(value, unit, target, where)
    except ReplayError as err:
        raise ImporterError(str(err)) from err


def parse_t0(text: str | None) -> int:
    """Epoch offset in ns from an ISO 8601 time ('2024-01-01T00:00:00Z'); None gives 0."""
    if not text:
        return 0
    try:
        dt = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError as err:
        raise ImporterError(f"--t0 {text!r} is not an ISO 8601 time: {err}") from err
    if dt.tzinfo is None:
        raise ImporterError(f"--t0 {text!r} needs a time zone (e.g. a trailing Z)")
    return round(dt.timestamp() * 1e9)


@dataclass(frozen=True)
class ImportSummary:
    """What an import wrote and what it refused, per topic."""

    source: str
    out: str
    written: Mapping[str, int]
    rejected: Mapping[str, Mapping[str, int]]
    flagged: Mapping[str, Mapping[str, int]] = field(default_factory=dict)
    empty_rows: int = 0
    bad_rows: Mapping[str, int] = field(default_factory=dict)  # ragged rows by reason
    examples: Mapping[str, str] = field(default_factory=dict)  # reason -> its first case
    warnings: tuple[str, ...] = ()

    def text(self) -> str:
        lines = [f"{self.source} -> {self.out}"]
        for topic in sorted(set(self.written) | set(self.rejected)):
            rej = {r: n for r, n in self.rejected.get(topic, {}).items() if n}
            line = f"  {topic}: {self.written.get(topic, 0)} written"
            flags = self.flagged.get(topic, {})
            if flags:
                line += (
                    " (flagged: " + ", ".join(f"{k} {n}" for k, n in sorted(flags.items())) + ")"
                )
            if rej:
                detail = ", ".join(f"{r} {n}" for r, n in sorted(rej.items()))
                line += f", {sum(rej.values())} rejected ({detail})"
            else:
                line += ", 0 rejected"
            lines.append(line)
        if self.empty_rows:
            lines.append(f"  {self.empty_rows} rows without any sample")
        for reason, n in sorted(self.bad_rows.items()):
            lines.append(f"  {n} rows refused: {reason}")
        for reason, example in sorted(self.examples.items()):
            lines.append(f"  {reason}, first: {example}")
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def write_import(
    source: str | Path,
    out: str | Path,
    samples: Iterable[tuple[str, dict[str, Any]] | tuple[str, str]],
    metadata: Mapping[str, Mapping[str, str]],
    examples: Mapping[str, str] | None = None,
) -> ImportSummary:
    """Validate and write candidate samples; ``(topic, reason)`` pairs count as rejects,
    ``("", reason)`` row markers as rows without a sample (``EMPTY_ROW``, ragged rows) and
    a value beyond its channel's plausible range as ``OUT_OF_RANGE`` (the first one named
    in ``examples``, beside the importer's own ``examples``: reason -> first case). An
    import that writes no sample is an ImporterError with the summary (and leaves no file).

    Time checks run per stream against the samples already accepted, so a row going back
    in time or repeating a time stamp is rejected, not reordered.
    """
    decoder = Decoder(clock_ns=None)
    extra: dict[str, Counter[str]] = {}
    flagged: dict[str, Counter[str]] = {}
    rows: Counter[str] = Counter()
    first: dict[str, str] = {}
    with LogWriter(out) as w:
        for name, data in metadata.items():
            w.add_metadata(name, data)
        for topic, fields in samples:
            if not topic:
                rows[str(fields)] += 1
                continue
            if isinstance(fields, str):
                extra.setdefault(topic, Counter())[fields] += 1
                continue
            why = channels.implausible(topic, fields)
            if why:
                extra.setdefault(topic, Counter())[OUT_OF_RANGE] += 1
                first.setdefault(OUT_OF_RANGE, why)
                continue
            result = decoder.accept(topic, fields)
            if isinstance(result, Message):
                w.write(topic, result.t_ns, codec.dumps(fields))
                for flag in fields.get("flags", ()):
                    flagged.setdefault(topic, Counter())[flag] += 1
        written = dict(w.counts)
    rejected: dict[str, dict[str, int]] = {}
    for topic, c in decoder.counts().items():
        rejected[topic] = {r: n for r, n in c.items() if r != "accepted"}
    for topic, c in extra.items():
        rejected.setdefault(topic, {}).update(c)
    summary = ImportSummary(
        source=str(source),
        out=str(out),
        written=written,
        rejected=rejected,
        flagged={t: dict(c) for t, c in flagged.items()},
        empty_rows=rows.pop(EMPTY_ROW[1], 0),
        bad_rows=dict(rows),
        examples={**(examples or {}), **first},  # the importer's, filled while it ran
    )
    if not any(written.values()):
        # a log without a sample is no result: nothing is left behind to be taken for one
        Path(out).unlink(missing_ok=True)
        raise ImporterError(f"{source}: no sample to write, {out} not kept\n{summary.text()}")
    return summary


def _period_s(t_s: np.ndarray, rpm: np.ndarray) -> float | None:
    """The period of a stick-slip-like oscillation of a speed (s), or None when the speed
    does not swing by half its mean at least three times. The crossings have a hysteresis
    of a quarter of the swing, so sensor noise does not count as cycles."""
    if rpm.size < 16:
        return None
    mean = float(np.mean(rpm))
    p5, p95 = np.percentile(rpm, [5.0, 95.0])
    swing = p95 - p5
    if not (mean > 0.0 and swing > 0.5 * mean):
        return None
    high, low = rpm > mean + 0.25 * swing, rpm < mean - 0.25 * swing
    state, ups = False, []
    for i in np.flatnonzero(high | low):
        if high[i] and not state:
            ups.append(t_s[i])
        state = bool(high[i])
    if len(ups) < 4:
        return None
    return (ups[-1] - ups[0]) / (len(ups) - 1)


def time_unit_warning(t_s: np.ndarray, rpm: np.ndarray, unit: str, column: str) -> str | None:
    """A warning when the time column's declared ``unit`` gives a speed's oscillation a
    period no stick-slip has (``STICK_SLIP_PERIOD_S``), naming the evidence (period,
    median step, span) and the unit that would fit; None when it fits or cannot be told."""
    period = _period_s(t_s, rpm)
    lo, hi = STICK_SLIP_PERIOD_S
    if period is None or lo <= period <= hi:
        return None
    per_s = quantities.convert(1.0, unit, "s", column)
    likely = [
        u for u in TIME_UNITS if lo <= period * quantities.convert(1.0, u, "s", u) / per_s <= hi
    ]
    steps = np.diff(t_s)
    return (
        f"time column {column!r} declared in {unit}: the speed then oscillates with a period "
        f"of {period:.4g} s (median step {np.median(steps):.4g} s, span "
        f"{t_s[-1] - t_s[0]:.4g} s), but stick-slip periods are {lo:g} .. {hi:g} s"
        + (f"; the column looks like {' or '.join(likely)}" if likely else "")
    )
