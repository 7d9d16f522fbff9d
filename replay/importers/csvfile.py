"""Importer of CSV logs with a column map.

The map (YAML) names the time column and, for each message field, its column and unit::

    time: {column: t, unit: s}
    surface.rpm: {column: SRPM, unit: rpm}
    surface.torque: {column: STOR, unit: kft.lbf}
    downhole.rpm: {column: DRPM, unit: rpm}

A field is named as in the message (``surface.torque_nm``) or without its unit suffix
(``surface.torque``); values are converted with pint to the unit of the field's name.
Several streams at different rates share one file: an empty cell means no sample of that
stream at that time, and a row yields a sample of a topic when any of the topic's cells is
filled. Required fields that a source does not measure are null.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import yaml

import schemas
from replay import ImporterError
from replay.importers import (
    BAD_CELL,
    BAD_TIME,
    EMPTY_ROW,
    LONG_ROW,
    SHORT_ROW,
    ImportSummary,
    convert,
    field_unit,
    time_unit_warning,
    write_import,
)
from replay.topics import DOWNHOLE, META_IMPORT, META_RIG, SURFACE, TRUTH

IMPORTABLE = (SURFACE.name, DOWNHOLE.name, TRUTH.name)

_MAP_SCHEMA = {
    "type": "object",
    "required": ["time"],
    "additionalProperties": {
        "type": "object",
        "additionalProperties": False,
        "required": ["column", "unit"],
        "properties": {"column": {"type": "string", "minLength": 1}, "unit": {"type": "string"}},
    },
}


@dataclass(frozen=True)
class Column:
    topic: str
    field: str
    column: str
    unit: str
    target_unit: str


def _topic_fields(topic: str) -> dict[str, Any]:
    return schemas.load(topic)["properties"]


def _resolve_field(topic: str, name: str, where: str) -> str:
    fields = _topic_fields(topic)
    if name in fields and field_unit(name):
        return name
    matches = [f for f in fields if field_unit(f) and f.startswith(name + "_")]
    if name == "rpm" or len(matches) != 1:
        known = sorted(f for f in fields if field_unit(f))
        raise ImporterError(f"{where}: {topic} has no field {name!r} (fields: {', '.join(known)})")
    return matches[0]


def load_column_map(path: str | Path) -> tuple[Column, list[Column]]:
    """The time column and the field columns of a map file."""
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        raise ImporterError(f"{path}: cannot read the column map: {err}") from err
    try:
        jsonschema.validate(data, _MAP_SCHEMA)
    except jsonschema.ValidationError as err:
        where = ".".join(str(p) for p in err.absolute_path) or "(top level)"
        raise ImporterError(f"{path}: {where}: {err.message}") from err
    t = data["time"]
    convert(1.0, t["unit"], "s", f"{path}: time.unit")
    time_col = Column("", "t_ns", t["column"], t["unit"], "s")
    columns = []
    for key, spec in data.items():
        if key == "time":
            continue
        topic, _, name = key.partition(".")
        if topic not in IMPORTABLE or not name:
            raise ImporterError(
                f"{path}: key {key!r} must be topic.field with topic one of {', '.join(IMPORTABLE)}"
            )
        fname = _resolve_field(topic, name, f"{path}: {key}")
        target = field_unit(fname)
        assert target is not None
        convert(1.0, spec["unit"], target, f"{path}: {key}.unit")
        columns.append(Column(topic, fname, spec["column"], spec["unit"], target))
    if not columns:
        raise ImporterError(f"{path}: maps no field")
    return time_col, columns


def _base(topic: str, t_ns: int) -> dict[str, Any]:
    """A sample with every required field that has no value yet set to null."""
    props = _topic_fields(topic)
    sample: dict[str, Any] = {"t_ns": t_ns}
    for name in schemas.load(topic)["required"]:
        if name != "t_ns" and "null" in props[name].get("type", []):
            sample[name] = None
    if topic == TRUTH.name:
        sample["effects"] = []
    return sample


def _number(cell: str) -> float | None:
    try:
        return float(cell)
    except ValueError:
        return None


def _samples(
    reader: csv.DictReader,
    time_col: Column,
    columns: list[Column],
    t0_ns: int,
    examples: dict[str, str],
    speeds: dict[str, list[tuple[float, float]]],
) -> Iterator[tuple[str, dict[str, Any] | str]]:
    """Candidate samples of every row; a ragged row (fewer or more cells than the header)
    is refused whole, its first line kept in ``examples``, and the (time, rpm) pairs of
    every stream in ``speeds`` (for the time unit check)."""
    by_topic: dict[str, list[Column]] = {}
    for c in columns:
        by_topic.setdefault(c.topic, []).append(c)
    width = len(reader.fieldnames or ())
    for row in reader:
        # DictReader keeps extra cells under None and fills missing ones with None
        ragged = LONG_ROW if None in row else SHORT_ROW if None in row.values() else None
        if ragged:
            n = width + len(row[None]) if None in row else sum(v is not None for v in row.values())
            examples.setdefault(ragged[1], f"line {reader.line_num}: {n} fields, header {width}")
            yield ragged
            continue
        filled = {
            topic: [c for c in cols if (row.get(c.column) or "").strip()]
            for topic, cols in by_topic.items()
        }
        topics = [t for t, cols in filled.items() if cols]
        if not topics:
            yield EMPTY_ROW
            continue
        t_s = _number((row.get(time_col.column) or "").strip())
        if t_s is None or not math.isfinite(t_s):
            for topic in topics:
                yield topic, BAD_TIME
            continue
        t_s = convert(t_s, time_col.unit, "s", "time")
        t_ns = t0_ns + round(t_s * 1e9)
        for topic in topics:
            sample = _base(topic, t_ns)
            bad = False
            for c in filled[topic]:
                value = _number(row[c.column].strip())
                if value is None:
                    bad = True
                    break
                sample[c.field] = convert(value, c.unit, c.target_unit, c.column)
            if not bad and isinstance(sample.get("rpm"), float):
                speeds.setdefault(topic, []).append((t_s, sample["rpm"]))
            yield topic, (BAD_CELL if bad else sample)


def _time_warnings(
    speeds: dict[str, list[tuple[float, float]]], time_col: Column
) -> tuple[str, ...]:
    """The time unit check on the bit speed, else the top speed."""
    for topic in (DOWNHOLE.name, SURFACE.name):
        if len(speeds.get(topic, ())) > 1:
            t, rpm = np.array(speeds[topic]).T
            warning = time_unit_warning(t, rpm, time_col.unit, time_col.column)
            return (f"{topic}: {warning}",) if warning else ()
    return ()


def import_csv(
    path: str | Path,
    columns_path: str | Path,
    rig: Mapping[str, str],
    out: str | Path,
    *,
    t0_ns: int = 0,
) -> ImportSummary:
    """Import a CSV log to MCAP with the column map and the rig description."""
    time_col, columns = load_column_map(columns_path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ImporterError(f"{path}: cannot read: {err}") from err
    try:
        dialect: Any = csv.Sniffer().sniff(text[:4096], delimiters=",;\t")
    except csv.Error:
        dialect = csv.excel
    reader = csv.DictReader(io.StringIO(text, newline=""), dialect=dialect)
    header = reader.fieldnames or []
    missing = [c.column for c in (time_col, *columns) if c.column not in header]
    if missing:
        raise ImporterError(
            f"{path}: column(s) {', '.join(missing)} of {columns_path} not in the header "
            f"({', '.join(header)})"
        )
    metadata = {
        META_RIG: dict(rig),
        META_IMPORT: {
            "importer": "csv",
            "file": Path(path).name,
            "columns": Path(columns_path).read_text(encoding="utf-8"),
        },
    }
    examples: dict[str, str] = {}
    speeds: dict[str, list[tuple[float, float]]] = {}
    samples = _samples(reader, time_col, columns, t0_ns, examples, speeds)
    summary = write_import(path, out, samples, metadata, examples)
    return dataclasses.replace(summary, warnings=_time_warnings(speeds, time_col))
