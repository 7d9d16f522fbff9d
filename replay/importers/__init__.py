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

from replay import ImporterError, ReplayError, codec, quantities
from replay.codec import Decoder, Message
from replay.mcaplog import LogWriter
from replay.quantities import unit_of as field_unit  # noqa: F401 (re-exported)

BAD_CELL = "bad_cell"  # a cell that is not a number
BAD_TIME = "bad_time"  # a row whose time cell is empty or not a number
EMPTY_ROW = ("", "empty_row")  # marker of a row that holds no sample at all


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
        return "\n".join(lines)


def write_import(
    source: str | Path,
    out: str | Path,
    samples: Iterable[tuple[str, dict[str, Any]] | tuple[str, str]],
    metadata: Mapping[str, Mapping[str, str]],
) -> ImportSummary:
    """Validate and write candidate samples; ``(topic, reason)`` pairs count as rejects
    and ``EMPTY_ROW`` markers as rows without any sample. An import that writes no sample
    is an ImporterError with the summary (and leaves no file).

    Time checks run per stream against the samples already accepted, so a row going back
    in time or repeating a time stamp is rejected, not reordered.
    """
    decoder = Decoder(clock_ns=None)
    extra: dict[str, Counter[str]] = {}
    flagged: dict[str, Counter[str]] = {}
    empty_rows = 0
    with LogWriter(out) as w:
        for name, data in metadata.items():
            w.add_metadata(name, data)
        for topic, fields in samples:
            if (topic, fields) == EMPTY_ROW:
                empty_rows += 1
                continue
            if isinstance(fields, str):
                extra.setdefault(topic, Counter())[fields] += 1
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
        empty_rows=empty_rows,
    )
    if not any(written.values()):
        # a log without a sample is no result: nothing is left behind to be taken for one
        Path(out).unlink(missing_ok=True)
        raise ImporterError(f"{source}: no sample to write, {out} not kept\n{summary.text()}")
    return summary
