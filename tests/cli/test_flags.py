"""Numeric flags are bounded by argparse before any work starts, naming the value and the
range; the ranges are the simulator's and the channel table's limits. Name lists must name
something."""

from __future__ import annotations

import pytest

from twin.cli import WOB_N, bounded, main, sweep
from twin.physics.base import above
from twin.sim.simulator import MAX_DURATION_S, MAX_RECORD_BYTES, MAX_STEP_S

SIM = ["simulate", "rig.yaml", "--model", "m.yaml", "--srpm", "100", "--wob", "1e5"]
LOG = ["log.mcap", "--model", "m.yaml"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["generate", "field", "--out", "o.mcap", "--duration", "1e9"],
            "--duration: 1e9 is outside",
        ),
        (["generate", "field", "--out", "o.mcap", "--surface-hz", "1e7"], "--surface-hz: 1e7"),
        (["generate", "field", "--out", "o.mcap", "--seed", "-1"], "--seed: -1 is outside"),
        ([*SIM, "--srpm", "1e6"], "--srpm: 1e6 is outside [-1000 .. 1000] rpm"),
        ([*SIM, "--wob", "-5"], "--wob: -5 is outside [0 .. 4e+06] N"),
        ([*SIM, "--dt", "10", "--duration", "5"], "--dt: 10 is outside (0 .. 1] s"),
        ([*SIM, "--duration", "nan"], "--duration: nan is outside"),
        (
            [*SIM, "--duration", "ten"],
            "--duration: 'ten': no number, nor a number with a unit of s",
        ),
        (["estimate", *LOG, "--dt", "0"], "--dt: 0 is outside (0 .. 1] s"),
        (["estimate", *LOG, "--wob", "1e9"], "--wob: 1e9 is outside"),
        (["diagnose", *LOG, "--out", "d", "--dt", "5"], "--dt: 5 is outside"),
        (["diagnose", *LOG, "--out", "d", "--jobs", "0"], "--jobs: 0 is outside"),
        (["calibrate", *LOG, "--fit", "law.mu", "--out", "o", "--iterations", "0"], "0 is outside"),
        (["calibrate", *LOG, "--fit", " , ", "--out", "o"], "--fit: no name in ' , '"),
        (["diagnose", *LOG, "--out", "d", "--effects", ","], "--effects: no name in ','"),
        (["export", "l.mcap", "--out", "d", "--topics", ""], "--topics: no name in ''"),
        (["alerts", "--offline", "l.mcap", "--hysteresis", "200"], "--hysteresis: 200 is outside"),
        (["alerts", "--offline", "l.mcap", "--window", "-1"], "--window: -1 is outside"),
        (["replay", "l.mcap", "--rig-id", "r", "--rate", "0"], "--rate: 0 is outside (0 .. 1e+06]"),
        (["replay", "l.mcap", "--rig-id", "r", "--rate", "fast"], "--rate: 'fast' is not float"),
        (["replay", "l.mcap", "--rig-id", "r", "--start", "-3"], "--start: -3 is outside"),
        (["map", "rig.yaml", "--model", "m", "--out", "o", "--srpm", "60:1e5:3"], "1e5 is outside"),
        (["map", "rig.yaml", "--model", "m", "--out", "o", "--wob", "1:2:0"], "0 is outside"),
        (["map", "rig.yaml", "--model", "m", "--out", "o", "--wob", "1:2"], "expected START:STOP"),
        (["up", "--duration", "0"], "--duration: 0 is outside"),
        (["corpus", "build", "d", "--duration", "0"], "--duration: 0 is outside"),
    ],
)
def test_an_out_of_range_flag_is_an_argparse_error_naming_value_and_range(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    # a nested command names itself whole (twin corpus build: error: ...)
    assert f"twin {argv[0]}" in err and ": error: argument" in err and message in err, err


def test_no_run_beyond_the_longest_duration_fits_the_memory_limit() -> None:
    # at the coarsest step and with two states a step costs 9 words
    assert pytest.approx(MAX_RECORD_BYTES) == MAX_DURATION_S / MAX_STEP_S * 9 * 8
    assert bounded(above(0.0, 2.0), "s")("1.5") == 1.5


@pytest.mark.parametrize(
    ("unit", "text", "si"),
    [
        ("N", "55klbf", 55 * 4448.2216152605),
        ("N", "244.2 kN", 244.2e3),
        ("N", "244200", 244.2e3),
        ("rpm", "120 RPM", 120.0),
        ("rpm", "12.566370614359172 rad/s", 120.0),
        ("s", "2 min", 120.0),
        ("s", "500ms", 0.5),
        ("m", "30 ft", 9.144),
    ],
)
def test_a_flag_takes_a_quantity_in_any_unit_of_its_kind(unit: str, text: str, si: float) -> None:
    assert bounded(above(0.0, 1e7), unit)(text) == pytest.approx(si)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([*SIM, "--wob", "1e4 klbf"], "--wob: 1e4 klbf (4.44822e+07 N) is outside [0 .. 4e+06] N"),
        ([*SIM, "--wob", "55 ft"], "--wob: '55 ft': cannot convert unit 'ft' to 'N'"),
        ([*SIM, "--srpm", "5 furlongs"], "--srpm: '5 furlongs'"),
        (["map", "rig.yaml", "--model", "m", "--out", "o", "--wob", "1kN:1e4klbf:3"], "outside"),
    ],
)
def test_a_quantity_flag_of_the_wrong_kind_or_beyond_the_range_is_refused(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_a_sweep_with_units_reaches_the_map_in_si() -> None:
    start, stop, count = sweep(WOB_N, "N")("50kN:67.4klbf:5").split(":")
    assert (float(start), float(stop), count) == (50e3, pytest.approx(67.4 * 4448.2216152605), "5")
