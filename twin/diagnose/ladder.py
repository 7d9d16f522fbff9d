"""Add the suggestions one at a time while the validation error keeps falling.

Rung 0 is the base model. Each next rung adds, to the model of the rung before, the best of
the suggestions still above the noise when refitted on that model (the ``LADDER_TRIES``
best of the first diagnosis are tried at each rung); the ladder stops when none is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from twin.diagnose.compare import predict
from twin.diagnose.data import Measured
from twin.diagnose.suggest import Suggestion, SuggestReport, score, suggest
from twin.diagnose.windows import Windows
from twin.physics.model import Model
from twin.rig import LumpedChain

LADDER_TRIES = 3
MAX_RUNGS = 4


@dataclass(frozen=True)
class Rung:
    label: str
    model: Model
    validation_cost: float
    rmse: dict[str, float]
    added: Suggestion | None = None

    def to_dict(self, base_cost: float) -> dict[str, Any]:
        return {
            "model": self.label,
            "effects": self.model.effect_names(),
            "added": None if self.added is None else self.added.effect,
            "params": None if self.added is None else self.added.params,
            "validation_cost": self.validation_cost,
            "reduction_pct_vs_base": 100.0 * (1.0 - self.validation_cost / base_cost),
            "rmse": self.rmse,
        }


def ladder(
    meas: Measured,
    chain: LumpedChain,
    model: Model,
    windows: Windows,
    dt_s: float,
    first: SuggestReport,
    jobs: int | None = None,
) -> list[Rung]:
    base = first.base_validation
    rungs = [Rung("base", model, base.cost, base.per_channel)]
    pool = [s.effect for s in first.suggestions[:LADDER_TRIES]]
    current, label, report = model, "base", first
    while pool and len(rungs) <= MAX_RUNGS:
        if report is not first:
            pool = [s.effect for s in report.suggestions if s.effect in pool]
        best = next((s for s in report.suggestions if s.effect in pool), None)
        if best is None:
            break
        current = best.model
        label = f"{label} + {best.effect}"
        after = score(meas, predict(chain, current, meas, dt_s), windows.validation)
        rungs.append(Rung(label, current, after.cost, after.per_channel, best))
        pool = [e for e in pool if e != best.effect]
        if not pool:
            break
        report = suggest(meas, chain, current, windows, dt_s, include=pool, jobs=jobs)
    return rungs
