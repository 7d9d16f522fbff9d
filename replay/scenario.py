"""The ``scenario`` record of a generated log: how its streams were acquired (rates, channel
noise, clocks, dropouts), what drove the run, and its truth model.

An MCAP metadata record holds strings only, so on the wire the record is
``{"name", "settings", "truth_model"}`` with ``settings`` a YAML document and
``truth_model`` the model YAML; a simulation's log has no ``settings``. The schema
``schemas/scenario.schema.json`` describes the record with its settings parsed. This module
alone writes and reads it (``ScenarioRecord.metadata``, ``ScenarioRecord.parse``,
``scenario_of``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

import jsonschema
import yaml

import schemas
from replay import ReplayError
from replay.mcaplog import Log
from replay.topics import META_SCENARIO


class ScenarioError(ReplayError):
    """A log's scenario record is invalid: names the file, the key and the value."""


@dataclass(frozen=True)
class ChannelRecord:
    """A measured field: the simulator output it samples and its sensor."""

    source: str
    noise_std: float  # in the field's unit
    encoder_ticks_per_rev: int | None = None  # speed from encoder counts, when set


@dataclass(frozen=True)
class StreamRecord:
    """How one stream (surface or downhole) was acquired."""

    rate_hz: float
    channels: Mapping[str, ChannelRecord]  # by wire field
    not_measured: tuple[str, ...]  # fields sent as null
    jitter_s: float
    interval_spread: float
    dropout_per_s: float
    dropout_mean_s: float
    clock_offset_s: float  # stream clock minus true time at t = 0
    clock_drift_ppm: float


@dataclass(frozen=True)
class AddedEffect:
    name: str
    params: Mapping[str, float]


@dataclass(frozen=True)
class Schedule:
    """The drive's knots: top-drive speed set point and applied WOB, linear in between."""

    t_s: tuple[float, ...]
    top_rpm: tuple[float, ...]
    wob_n: tuple[float, ...]


@dataclass(frozen=True)
class TruthRecord:
    rate_hz: float
    clock: str


@dataclass(frozen=True)
class ScenarioSettings:
    scenario: str
    source: str  # where the scenario's figures come from
    rig: str
    generator: str
    duration_s: float
    seed: int
    t0_ns: int  # the run starts from rest at this time
    simulation_dt_s: float
    added_effects: tuple[AddedEffect, ...]
    schedule: Schedule
    shared_daq: bool  # one acquisition clock for both streams
    surface: StreamRecord
    downhole: StreamRecord
    truth: TruthRecord

    def stream(self, name: str) -> StreamRecord:
        """The ``surface`` or ``downhole`` stream."""
        if name not in ("surface", "downhole"):
            raise ScenarioError(f"scenario record: no stream {name!r}")
        stream: StreamRecord = getattr(self, name)
        return stream


@dataclass(frozen=True)
class ScenarioRecord:
    name: str
    settings: ScenarioSettings | None  # None: a simulation, not an acquisition
    truth_model: str  # model YAML

    def metadata(self) -> dict[str, str]:
        """The MCAP metadata record (keys in field order, settings as block YAML)."""
        out = {"name": self.name}
        if self.settings is not None:
            out["settings"] = yaml.safe_dump(_plain(self.settings), sort_keys=False)
        out["truth_model"] = self.truth_model
        return out

    @classmethod
    def parse(cls, record: Any, source: str) -> ScenarioRecord:
        """The record as stored (a mapping of strings) from ``source``; a ScenarioError
        names the source, the key and the value."""
        if not isinstance(record, Mapping):
            raise ScenarioError(f"{source}: scenario record: not a mapping: {record!r}")
        doc: dict[str, Any] = dict(record)
        if isinstance(doc.get("settings"), str):
            try:
                doc["settings"] = yaml.safe_load(doc["settings"])
            except yaml.YAMLError as err:
                raise ScenarioError(
                    f"{source}: scenario record: settings: not valid YAML: {err}"
                ) from err
        _validate(doc, source)
        settings = doc.get("settings")
        return cls(
            name=doc["name"],
            settings=None if settings is None else _settings(settings),
            truth_model=doc["truth_model"],
        )


def scenario_of(log: Log) -> ScenarioRecord | None:
    """The log's scenario record, if it has one."""
    record = log.metadata.get(META_SCENARIO)
    return None if record is None else ScenarioRecord.parse(record, str(log.path))


@cache
def _validator() -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(schemas.load("scenario"))


def _validate(doc: dict[str, Any], source: str) -> None:
    errors = list(_validator().iter_errors(doc))
    if errors:
        # the deepest error names the key that is wrong, not the object that holds it
        err = max(errors, key=lambda e: len(e.absolute_path))
        key = ".".join(str(p) for p in err.absolute_path) or "(record)"
        value = repr(err.instance)
        value = value if len(value) <= 80 else value[:76] + " ..."
        raise ScenarioError(f"{source}: scenario record: {key} = {value}: {err.message}")


def _plain(value: Any) -> Any:
    """Dataclasses to dicts in field order (unset optional fields left out), tuples to
    lists: what ``yaml.safe_dump`` writes."""
    if dataclasses.is_dataclass(value):
        return {
            f.name: _plain(v)
            for f in dataclasses.fields(value)
            if (v := getattr(value, f.name)) is not None
        }
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


# The schema's keys are the field names, so a validated document fills the dataclasses.
def _stream(d: dict[str, Any]) -> StreamRecord:
    return StreamRecord(
        **{
            **d,
            "channels": {f: ChannelRecord(**c) for f, c in d["channels"].items()},
            "not_measured": tuple(d["not_measured"]),
        }
    )


def _settings(d: dict[str, Any]) -> ScenarioSettings:
    return ScenarioSettings(
        **{
            **d,
            "added_effects": tuple(AddedEffect(**e) for e in d["added_effects"]),
            "schedule": Schedule(**{k: tuple(v) for k, v in d["schedule"].items()}),
            "surface": _stream(d["surface"]),
            "downhole": _stream(d["downhole"]),
            "truth": TruthRecord(**d["truth"]),
        }
    )
