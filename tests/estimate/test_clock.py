"""The downhole clock measured from the data: a tool's bit speed stamped on a clock that
runs ahead is laid back onto the surface-only estimate; a steady bit says it cannot be
measured instead of picking a shift; a log without a record of its sensors is fused on the
clock measured from it."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from replay.mcaplog import read_log
from twin.data import model_path
from twin.estimate import EstimationError
from twin.estimate.clock import MAX_MISFIT, MIN_CONTRAST, fit_offset, search_half_range_s
from twin.estimate.config import FilterConfig
from twin.estimate.offline import MEASURED_CLOCK, config_for_log, estimate_file
from twin.gaps import STICK_SLIP_PER_MODE_PERIOD
from twin.generator import GenerateSettings, generate
from twin.physics.model import load_model

PERIOD_S = 8.0


def stick_slip_rpm(t_s: np.ndarray) -> np.ndarray:
    """A bit at rest for 3 s of each 8 s cycle, then a slip hump up to 250 rpm."""
    phase = np.mod(t_s, PERIOD_S)
    slip = np.clip(phase - 3.0, 0.0, None)
    return np.where(phase < 3.0, 0.0, 250.0 * np.sin(np.pi * slip / (PERIOD_S - 3.0)) ** 2)


def test_a_tool_clock_ahead_is_found_to_a_few_milliseconds() -> None:
    rng = np.random.default_rng(3)
    ref_t = np.arange(0.0, 120.0, 0.01)
    # the surface-only estimate: right to a few per cent, as on the corpus
    ref = stick_slip_rpm(ref_t) + rng.normal(0.0, 4.0, ref_t.size)
    true_t = np.arange(0.0, 120.0, 0.02)
    tool = stick_slip_rpm(true_t) + rng.normal(0.0, 1.0, true_t.size)
    fit = fit_offset(ref_t, ref, true_t + 0.37, tool, half_range_s=4.0, step_s=0.01)
    assert fit.resolved
    assert fit.offset_s == pytest.approx(0.37, abs=0.005)
    assert fit.contrast < 0.1
    # the grid's best point alone would be off by up to half a step: the parabola refines it
    fine = fit_offset(ref_t, ref, true_t + 0.374, tool, half_range_s=4.0, step_s=0.01)
    assert fine.offset_s == pytest.approx(0.374, abs=0.003)


def test_a_steady_bit_has_nothing_to_align_on() -> None:
    rng = np.random.default_rng(4)
    ref_t = np.arange(0.0, 60.0, 0.01)
    true_t = np.arange(0.0, 60.0, 0.02)
    fit = fit_offset(
        ref_t,
        100.0 + rng.normal(0.0, 1.0, ref_t.size),
        true_t + 0.3,
        100.0 + rng.normal(0.0, 1.0, true_t.size),
        half_range_s=4.0,
        step_s=0.01,
    )
    assert fit.contrast > MIN_CONTRAST
    assert not fit.resolved


def test_the_search_spans_half_a_stick_slip_period_each_way() -> None:
    assert search_half_range_s(0.13) == pytest.approx(0.5 * STICK_SLIP_PER_MODE_PERIOD / 0.13)
    with pytest.raises(EstimationError, match="first mode"):
        search_half_range_s(0.0)


def test_too_little_overlap_is_refused() -> None:
    ref_t = np.arange(0.0, 10.0, 0.01)
    with pytest.raises(EstimationError, match="too few downhole samples"):
        fit_offset(ref_t, np.zeros(ref_t.size), np.array([50.0]), np.zeros(1), 4.0, 0.01)


def test_an_estimate_that_misses_the_cycle_does_not_set_the_clock() -> None:
    rng = np.random.default_rng(5)
    ref_t = np.arange(0.0, 120.0, 0.01)
    true_t = np.arange(0.0, 120.0, 0.02)
    tool = stick_slip_rpm(true_t) + rng.normal(0.0, 1.0, true_t.size)
    # an estimate with the right period and a wrong shape: a shift still fits best
    wrong = 100.0 + 80.0 * np.sin(2 * np.pi * ref_t / PERIOD_S)
    fit = fit_offset(ref_t, wrong, true_t + 0.37, tool, half_range_s=4.0, step_s=0.01)
    assert fit.contrast < MIN_CONTRAST
    assert fit.rmse_rpm > MAX_MISFIT * fit.tool_std_rpm
    assert not fit.resolved


def test_a_log_that_does_not_document_the_tools_clock_is_fused_on_the_measured_one(
    tmp_path: Path, rewrite_log: Callable[..., Path]
) -> None:
    src = tmp_path / "field.mcap"
    generate(GenerateSettings("field", duration_s=40.0, seed=2, surface_hz=50.0), src)
    documented_s = config_for_log(read_log(src), FilterConfig()).downhole_clock_offset_s
    ahead_ns = 800_000_000  # further ahead than the reorder window holds a sample

    def tool_ahead(topic: str, log_ns: int, fields: dict) -> tuple[int, dict]:
        if topic == "downhole":
            fields["t_ns"] += ahead_ns
            return log_ns + ahead_ns, fields
        return log_ns, fields

    log = rewrite_log(src, tmp_path / "ahead.mcap", tool_ahead, drop=("scenario",))
    model = load_model(model_path("field-model1"))
    _, scores = estimate_file(log, model, with_score=True, say=lambda line: None)
    assert scores is not None
    clock = scores["downhole_clock"]
    assert clock["source"] == MEASURED_CLOCK
    assert clock["offset_s"] == pytest.approx(documented_s + ahead_ns * 1e-9, abs=0.02)
    # the tool's samples come late in the log by as much: still fused, on target
    assert scores["realtime"]["fused"]["bit_rpm_rmse_pct_of_srpm"] <= 2.0
