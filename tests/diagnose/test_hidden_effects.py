"""The acceptance test: a log with a hidden effect, diagnosed with a base model that lacks
it. The effect must be the first suggestion, its fitted parameters within 25 % of the
generating ones, and the validation RMSE of the channel it affects must fall by >= 50 %;
a log without a hidden effect must yield no suggestion above the noise."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from twin.data import model_path
from twin.diagnose.compare import step_for
from twin.diagnose.data import load_measured
from twin.diagnose.suggest import SuggestReport, suggest
from twin.diagnose.windows import Windows
from twin.physics.model import load_model

BASE = {"field": "field-model1", "aberdeen-lab": "aberdeen-lab-model"}
# Generating parameters; formation_change at 20 s of the 30 s run.
HIDDEN = {
    "stribeck": {"delta_mu": 0.2, "omega_s": 1.0},
    "hysteresis": {"beta1": 0.2, "beta2": 1.0},
    "bit_lobes": {"n": 3, "a": 0.1},
    "borehole_friction": {"mu": 0.4},
    "formation_change": {"t": 20.0, "mu_scale": 1.3},
    "sensor_delay": {"delay_s": 0.5},
}

# seeds differ per scenario so that the suite covers several sensor-noise realizations
CASES = [
    pytest.param(scenario, effect, seed, id=f"{scenario}-{effect}-{seed}")
    for scenario, seed in (("field", 1), ("aberdeen-lab", 2))
    for effect in HIDDEN
]
# A formation change is told from effects that reshape every cycle by the cycles after it:
# on the field well (stick-slip period about 9 s) the log runs 20 s past the change (two
# cycles); with one cycle after it, effects such as hysteresis win back as much error.
DURATION_S = {("field", "formation_change"): 40.0}  # others: the fixture's default
MORE_SEEDS = [
    pytest.param(
        scenario,
        effect,
        seed,
        id=f"{scenario}-{effect}-{seed}",
        marks=pytest.mark.slow,
    )
    for scenario, seed in (("field", 3), ("aberdeen-lab", 4))
    for effect in HIDDEN
]


def diagnose(path, scenario: str, without: str | None) -> SuggestReport:
    meas = load_measured(path)
    model = load_model(model_path(BASE[scenario]))
    model = model.without_effect(without) if without else model
    chain = meas.rig
    assert chain is not None
    return suggest(meas, chain, model, Windows(0.0, meas.t_end_s), step_for(meas))


@pytest.mark.parametrize(("scenario", "effect", "seed"), CASES + MORE_SEEDS)
def test_hidden_effect_is_found(
    generated, record_result: Callable[..., None], scenario: str, effect: str, seed: int
) -> None:
    path = generated(scenario, effect, HIDDEN[effect], seed, DURATION_S.get((scenario, effect)))
    report = diagnose(path, scenario, effect)
    names = [s.effect for s in report.suggestions]
    assert names and names[0] == effect, (
        f"{effect} should be first; suggestions {names}, tried "
        + ", ".join(f"{s.effect} {s.total_reduction_pct:.0f}%" for s in report.rejected)
    )
    best = report.suggestions[0]
    for name, value in HIDDEN[effect].items():
        if name in best.fitted:
            fitted = best.fitted[name]["value"]
            assert abs(fitted - value) <= 0.25 * abs(value), f"{name}: {fitted} vs {value}"
        else:  # fixed from the residual signature (number of lobes) or a default
            assert best.params[name] == value, f"{name}: {best.params[name]} vs {value}"
    assert best.reduction_pct >= 50.0, f"{best.channel}: only {best.reduction_pct:.0f} % lower"
    assert best.rmse_after <= 0.5 * best.rmse_before
    assert best.evidence.text
    record_result(
        "diagnose_hidden_effects",
        scenario=scenario,
        seed=seed,
        effect=effect,
        fitted={k: v["value"] for k, v in best.fitted.items()},
        generating=HIDDEN[effect],
        channel=best.channel,
        rmse_before=best.rmse_before,
        rmse_after=best.rmse_after,
        reduction_pct=best.reduction_pct,
    )


@pytest.mark.parametrize(
    ("scenario", "seed"),
    [
        ("field", 1),
        ("aberdeen-lab", 2),
        pytest.param("field", 3, marks=pytest.mark.slow),
        pytest.param("aberdeen-lab", 4, marks=pytest.mark.slow),
    ],
)
def test_no_hidden_effect_no_suggestion(
    generated, record_result: Callable[..., None], scenario: str, seed: int
) -> None:
    report = diagnose(generated(scenario, None, {}, seed), scenario, None)
    assert report.suggestions == [], [
        (s.effect, s.total_reduction_pct, s.z, s.z_input) for s in report.suggestions
    ]
    assert report.rejected, "the candidates were tried"
    top = max(report.rejected, key=lambda s: s.total_reduction_pct)
    record_result(
        "diagnose_no_hidden_effect",
        scenario=scenario,
        seed=seed,
        best_rejected=top.effect,
        total_reduction_pct=top.total_reduction_pct,
        z_input=top.z_input,
    )
