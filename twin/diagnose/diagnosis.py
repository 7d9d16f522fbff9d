"""One diagnosis of a model against a log: compare, where it fails, which effect is
missing, the ladder and the residual model; the result as ``diagnosis.json`` data."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twin.diagnose.compare import Prediction, metrics, predict
from twin.diagnose.data import Measured
from twin.diagnose.ladder import Rung, ladder
from twin.diagnose.regimes import where_it_fails
from twin.diagnose.residual import arx_residual
from twin.diagnose.suggest import SuggestReport, suggest
from twin.diagnose.windows import Windows
from twin.physics.model import Model
from twin.rig import LumpedChain

DIAGNOSIS_VERSION = 1


@dataclass(frozen=True)
class Diagnosis:
    meas: Measured
    chain: LumpedChain
    model: Model
    windows: Windows
    dt_s: float
    base: Prediction
    report: SuggestReport
    failures: dict[str, Any]
    base_metrics: dict[str, Any]
    best_metrics: dict[str, Any] | None
    rungs: list[Rung] = field(default_factory=list)
    arx: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        rep = self.report
        d: dict[str, Any] = {
            "version": DIAGNOSIS_VERSION,
            "log": self.meas.source,
            "rig": self.chain.name,
            "model": self.model.to_dict(),
            "windows": self.windows.to_dict(),
            "simulation_dt_s": self.dt_s,
            "metrics": self.base_metrics,
            "failures": self.failures["failures"],
            "regimes": self.failures["regimes"],
            "suggestions": [s.to_dict() for s in rep.suggestions],
            "not_above_noise": [s.to_dict() for s in rep.rejected],
            "could_not_run": rep.failed,
            "noise": {
                "validation_cost_base": rep.base_validation.cost,
                "validation_cost_input_noise_runs": rep.chance_costs.tolist(),
            },
            "residual": rep.residual_description,
        }
        if self.best_metrics is not None:
            d["metrics_with_best_suggestion"] = self.best_metrics
        if not rep.suggestions:
            d["verdict"] = no_suggestion_text(rep)
        else:
            best = rep.suggestions[0]
            d["verdict"] = (
                f"missing effect: {best.effect} ({best.evidence.text}); validation RMSE of "
                f"{best.channel} {best.rmse_before:.4g} -> {best.rmse_after:.4g} "
                f"({best.reduction_pct:.0f} % lower)"
            )
        if self.rungs:
            base_cost = self.rungs[0].validation_cost
            d["ladder"] = [r.to_dict(base_cost) for r in self.rungs]
        if self.arx is not None:
            d["residual_model"] = self.arx
        if self.meas.notes:
            d["notes"] = list(self.meas.notes)
        return _finite(d)


def no_suggestion_text(rep: SuggestReport) -> str:
    """What the residual is when no library effect explains it."""
    parts = []
    for c, desc in rep.residual_description.items():
        corr = desc.get("correlation", {})
        top = max(corr, key=lambda k: abs(corr[k])) if corr else None
        what = f", correlates most with {top} (r = {corr[top]:+.2f})" if top else ""
        parts.append(f"{c}: RMS {desc['rms']:.4g}, dominant {desc['dominant_hz']:.2f} Hz{what}")
    return (
        "no effect in the library lowers the validation error above the noise; the residual: "
        + "; ".join(parts)
    )


def _finite(x: Any) -> Any:
    """JSON has no inf/nan: they become null."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def run_diagnosis(
    meas: Measured,
    chain: LumpedChain,
    model: Model,
    windows: Windows,
    dt_s: float,
    *,
    with_ladder: bool = False,
    residual: str | None = None,
    include: list[str] | None = None,
    jobs: int | None = None,
    progress: bool = False,
) -> Diagnosis:
    """The diagnosis of a log; ``progress`` shows bars on stderr (a terminal only)."""
    base = predict(chain, model, meas, dt_s, windows.t_end_s)
    rep = suggest(
        meas,
        chain,
        model,
        windows,
        dt_s,
        base_pred=base,
        include=include,
        jobs=jobs,
        progress=progress,
    )
    fails = where_it_fails(meas, model, base, windows.t_start_s, windows.t_end_s)
    t0, t1 = windows.t_start_s, windows.t_end_s
    base_metrics = metrics(meas, base, t0, t1)
    best_metrics = None
    if rep.suggestions:
        best = rep.suggestions[0]
        best_metrics = metrics(meas, predict(chain, best.model, meas, dt_s, t1), t0, t1)
    rungs = ladder(meas, chain, model, windows, dt_s, rep, jobs) if with_ladder else []
    arx = arx_residual(meas, base, windows) if residual == "arx" else None
    return Diagnosis(
        meas, chain, model, windows, dt_s, base, rep, fails, base_metrics, best_metrics, rungs, arx
    )
