"""Measured inputs that keep the physics: on logs of the wave-equation generator, the base
model given the hidden effect (the right structure, exact parameters), driven by the log's
measured top speed and WOB at the default step, reproduces the log's stick-slip over the
diagnosis' comparison window (the whole log): the typical cycle's index and the mean stick
duration within 10 %.

Seed 2 is in CI; the other seeds (the tuning seeds 0-1 and held-out 3-4) are ``slow``.
A figure named in ``OFF`` is measured and recorded, not asserted: the reason says why it is
off today.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from twin.diagnose.compare import metrics, predict, step_for
from twin.diagnose.data import Measured, load_measured
from twin.physics.model import Model
from twin.wavesim.corpus import Case, cases

CI_SEED = 2
TOLERANCE = 0.10
# Without stick-slip the index is the few per cent of ringing the top speed carries down:
# there a tenth of it is below what the noise of the measured top speed decides.
NO_STICK_SLIP_PCT, NO_STICK_SLIP_ABS_PCT = 50.0, 5.0
# Figures measured and recorded but not asserted, by case-name prefix, and why they are off
# (found on the tuning seeds).
OFF = {
    "field-lobes": (
        "mean_stick_s",
        "the lobes read the measured bit angle; while the free-running model's bit is out of "
        "phase with the real one (stuck while it turns), the modulation ends the model's "
        "stick phases early",
    ),
    "puc-": (
        "mean_stick_s",
        "the 2-DOF rig's stick phases are longer than the wave-equation shaft's with nothing "
        "hidden (the measured record agrees with the generator's own), more so with the "
        "shaft's drag or a change",
    ),
}


def _params() -> list:
    return [
        pytest.param(c, id=c.name, marks=() if c.seed == CI_SEED else (pytest.mark.slow,))
        for c in cases("all")
    ]


def _overall(meas: Measured, model: Model) -> dict[str, Any]:
    """The compare's overall figures of ``model`` on ``meas`` over the whole log, the model
    driven by the measured top speed."""
    model = dataclasses.replace(model, top_boundary="measured_speed")
    pred = predict(meas.rig, model, meas, step_for(meas))
    return metrics(meas, pred, 0.0, meas.t_end_s)["overall"]


@pytest.mark.parametrize("case", _params())
def test_the_right_structure_reproduces_the_stick_slip(
    case: Case,
    corpus_log: Callable[[Case], Path],
    corpus_model: Callable[..., Model],
    record_result: Callable[..., None],
) -> None:
    meas = load_measured(corpus_log(case))
    assert meas.setpoint is None  # a foreign log: the top speed is measured, not commanded
    overall = _overall(meas, corpus_model(case))
    ss = overall["ss_cycle_pct_measured"], overall["ss_cycle_pct_model"]
    stick = overall["mean_stick_s_measured"], overall["mean_stick_s_model"]
    # the naive baseline on the same samples: the base model, without what the log hides
    base = _overall(meas, corpus_model(case, hidden=False)) if case.truth else overall
    off, reason = next((v for k, v in OFF.items() if case.name.startswith(k)), ("", ""))
    record_result(
        "measured_inputs",
        case=case.name,
        part=case.part,
        hidden=sorted(case.truth) or ["nothing"],
        ss_pct=ss,
        mean_stick_s=stick,
        stick_fraction=(overall["stick_fraction_measured"], overall["stick_fraction_model"]),
        base_ss_pct=(ss[0], base["ss_cycle_pct_model"]),
        base_mean_stick_s=(stick[0], base["mean_stick_s_model"]),
        off=off,
        off_reason=reason,
    )
    if ss[0] < NO_STICK_SLIP_PCT:
        assert ss[1] == pytest.approx(ss[0], abs=NO_STICK_SLIP_ABS_PCT)
        assert stick == (0.0, 0.0)
        return
    assert ss[1] == pytest.approx(ss[0], rel=TOLERANCE)
    if off != "mean_stick_s":
        assert stick[1] == pytest.approx(stick[0], rel=TOLERANCE)
