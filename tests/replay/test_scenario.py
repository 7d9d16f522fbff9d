"""The typed scenario record: what the generator writes reads back equal, whatever the record
holds survives a write and a read, and a bad record is refused with its file, key and value."""

from __future__ import annotations

import string
from dataclasses import replace
from pathlib import Path

import jsonschema
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import schemas
from replay.mcaplog import LogWriter, read_log
from replay.scenario import (
    AddedEffect,
    ChannelRecord,
    ScenarioError,
    ScenarioRecord,
    ScenarioSettings,
    Schedule,
    StreamRecord,
    TruthRecord,
    scenario_of,
)
from replay.topics import META_SCENARIO
from twin.generator import GenerateSettings, generate
from twin.generator.scenarios import SCENARIOS
from twin.physics.model import parse_model


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_the_generators_record_reads_back_equal(name: str, tmp_path: Path) -> None:
    path = tmp_path / f"{name}.mcap"
    effects = (("sensor_delay", {"delay_s": 0.05}),)
    generate(GenerateSettings(name, duration_s=12.0, seed=4, effects=effects), path)
    log = read_log(path)
    stored = log.metadata[META_SCENARIO]
    record = scenario_of(log)
    assert record is not None and record.settings is not None
    assert record.metadata() == stored  # read, then written again: the same strings
    assert ScenarioRecord.parse(record.metadata(), "again") == record
    sc, s = SCENARIOS[name], record.settings
    assert (record.name, s.scenario, s.rig, s.seed, s.duration_s) == (name, name, sc.rig, 4, 12.0)
    assert s.added_effects == (AddedEffect("sensor_delay", {"delay_s": 0.05}),)
    assert s.surface.rate_hz == sc.surface.rate_hz
    assert s.downhole.clock_offset_s == sc.downhole.clock_offset_s
    assert set(s.downhole.channels) == {c.field for c in sc.downhole.channels}
    assert parse_model(stored["truth_model"]).name == sc.model


def test_the_schema_is_a_valid_draft_2020_12_schema() -> None:
    jsonschema.Draft202012Validator.check_schema(schemas.load("scenario"))


def test_a_simulation_record_has_no_settings() -> None:
    record = ScenarioRecord("simulate", None, "name: m\n")
    assert record.metadata() == {"name": "simulate", "truth_model": "name: m\n"}
    assert ScenarioRecord.parse(record.metadata(), "here") == record


def _stream(rate_hz: float = 100.0) -> StreamRecord:
    return StreamRecord(
        rate_hz=rate_hz,
        channels={
            "rpm": ChannelRecord("omega_top_rad_s", 0.5, 1024),
            "torque_nm": ChannelRecord("surface_torque_nm", 250.0),
        },
        not_measured=("bit_depth_m",),
        jitter_s=0.001,
        interval_spread=0.1,
        dropout_per_s=0.0,
        dropout_mean_s=0.0,
        clock_offset_s=0.35,
        clock_drift_ppm=20.0,
    )


SETTINGS = ScenarioSettings(
    scenario="field",
    source="seed 000",
    rig="field-5200m",
    generator="drill-twin",
    duration_s=60.0,
    seed=1,
    t0_ns=1_704_067_200_000_000_000,
    simulation_dt_s=0.001,
    added_effects=(),
    schedule=Schedule((0.0, 10.0), (0.0, 120.0), (0.0, 1e5)),
    shared_daq=False,
    surface=_stream(),
    downhole=_stream(50.0),
    truth=TruthRecord(50.0, "true time"),
)


def _write_and_read(record: dict[str, str], tmp_path: Path) -> ScenarioRecord | None:
    path = tmp_path / "s.mcap"
    with LogWriter(path) as w:
        w.add_metadata(META_SCENARIO, record)
    return scenario_of(read_log(path))


def test_a_record_survives_a_log(tmp_path: Path) -> None:
    record = ScenarioRecord("field", SETTINGS, "name: m\n")
    assert _write_and_read(record.metadata(), tmp_path) == record


def _settings_text(**changes: object) -> str:
    doc = yaml.safe_load(ScenarioRecord("f", SETTINGS, "").metadata()["settings"])
    for dotted, value in changes.items():
        *parents, key = dotted.split("__")
        node = doc
        for p in parents:
            node = node[p]
        if value is None:
            del node[key]
        else:
            node[key] = value
    return yaml.safe_dump(doc, sort_keys=False)


@pytest.mark.parametrize(
    ("changes", "key", "value"),
    [
        ({"surface__rate_hz": -5.0}, "settings.surface.rate_hz", "-5.0"),
        ({"downhole__clock_offset_s": "late"}, "settings.downhole.clock_offset_s", "'late'"),
        ({"t0_ns": 1.5}, "settings.t0_ns", "1.5"),
        ({"seed": None}, "settings", "'scenario': 'field'"),
        ({"surface__channels__rpm__noise_std": -1}, "surface.channels.rpm.noise_std", "-1"),
        ({"surface__channels__rpm__encoder_ticks_per_rev": 0}, "encoder_ticks_per_rev", "0"),
        ({"shared_daq": "yes please"}, "settings.shared_daq", "'yes please'"),
        ({"extra_knob": 3}, "settings", "extra_knob"),
    ],
)
def test_a_bad_record_names_the_file_the_key_and_the_value(
    changes: dict[str, object], key: str, value: str, tmp_path: Path
) -> None:
    record = {"name": "f", "settings": _settings_text(**changes), "truth_model": ""}
    with pytest.raises(ScenarioError) as err:
        _write_and_read(record, tmp_path)
    text = str(err.value)
    assert str(tmp_path / "s.mcap") in text and key in text and value in text


@pytest.mark.parametrize(
    ("record", "key"),
    [
        ({"truth_model": ""}, "(record)"),
        ({"name": "f", "truth_model": "", "settings": "a: [1\n"}, "settings: not valid YAML"),
        ({"name": "f", "truth_model": "", "settings": "[1, 2]\n"}, "settings = [1, 2]"),
    ],
)
def test_a_record_that_is_no_settings_document_is_refused(
    record: dict[str, str], key: str, tmp_path: Path
) -> None:
    with pytest.raises(ScenarioError, match="scenario record") as err:
        _write_and_read(record, tmp_path)
    assert key in str(err.value)


def test_a_record_that_is_no_mapping_is_refused() -> None:
    with pytest.raises(ScenarioError, match="zenoh reply: scenario record: not a mapping"):
        ScenarioRecord.parse(["name"], "zenoh reply")


_names = st.text(string.ascii_letters + "-_ ", min_size=1, max_size=12)
_finite = st.floats(-1e9, 1e9, allow_nan=False)
_positive = st.floats(1e-3, 1e6, allow_nan=False)
_nonneg = st.floats(0.0, 1e3, allow_nan=False)
_channel = st.builds(ChannelRecord, _names, _nonneg, st.one_of(st.none(), st.integers(1, 1 << 20)))
_stream_records = st.builds(
    StreamRecord,
    rate_hz=_positive,
    channels=st.dictionaries(_names, _channel, max_size=4),
    not_measured=st.lists(_names, max_size=3).map(tuple),
    jitter_s=_nonneg,
    interval_spread=st.floats(0.0, 0.49),
    dropout_per_s=_nonneg,
    dropout_mean_s=_nonneg,
    clock_offset_s=_finite,
    clock_drift_ppm=_finite,
)
_knots = st.lists(_finite, max_size=5).map(tuple)
_records = st.builds(
    ScenarioRecord,
    name=_names,
    settings=st.one_of(
        st.none(),
        st.builds(
            replace,
            st.just(SETTINGS),
            seed=st.integers(0, 2**32),
            t0_ns=st.integers(-(2**62), 2**62),
            duration_s=_positive,
            added_effects=st.lists(
                st.builds(AddedEffect, _names, st.dictionaries(_names, _finite, max_size=3)),
                max_size=2,
            ).map(tuple),
            schedule=st.builds(Schedule, _knots, _knots, _knots),
            shared_daq=st.booleans(),
            surface=_stream_records,
            downhole=_stream_records,
        ),
    ),
    truth_model=st.text(max_size=40),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_records)
def test_any_valid_record_reads_back_equal(record: ScenarioRecord) -> None:
    assert ScenarioRecord.parse(record.metadata(), "mem") == record
