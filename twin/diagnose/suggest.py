"""Which effect is missing: every registered effect (plug-ins included) not in the model is
added, its few parameters are fitted on the fit window, and it is scored on the held-out
validation window. Suggestions are ranked by the fall of the validation error; each carries
the residual signature that explains it (``twin.diagnose.evidence``).

A suggestion counts only when its validation improvement stands above the noise, in two
senses, both at ``Z_NOISE`` standard errors:

* sensor noise: the fall of the validation mean squared error (normalized per channel) must
  exceed what the measured white noise of each channel could produce by chance for the same
  change of the model output (``significance``);
* input noise: a free run through stick-slip amplifies the noise of its inputs (the logged
  WOB, a measured top speed) into a drift of the stick-slip phase, so the validation error
  of the base model itself is uncertain; the base is rerun under ``N_CHANCE`` input
  realizations with the measured input noise added (``chance_costs``), and the candidate's
  validation cost must lie ``Z_NOISE`` of their standard deviations below their mean. Any
  parameter that shifts the phase can win back part of that drift, which is not an effect.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from twin.diagnose import DiagnosisError
from twin.diagnose.bounds import Param, fitted_names, param_for
from twin.diagnose.compare import Prediction, predict
from twin.diagnose.data import Measured, Series, noise_std, smooth
from twin.diagnose.evidence import Evidence, Residuals, signature
from twin.diagnose.fitting import FitResult, Search, refine, scan, unrefined
from twin.diagnose.windows import Windows
from twin.errors import EXPECTED_ERRORS
from twin.physics.base import EFFECTS, EffectBase
from twin.physics.model import Model, build_effect
from twin.rig import LumpedChain

Z_NOISE = 3.0  # one-sided, about 0.1 % false alarms per candidate under Gaussian noise
N_CHANCE = 8  # input-noise realizations of the base run
MAX_ITERATIONS = 6  # least-squares evaluations per refined candidate
REFINE_TOP = 5  # candidates refined by least squares after the coarse scan


@dataclass(frozen=True)
class Scored:
    """A model judged on the validation window."""

    pred: Prediction
    cost: float  # sum over channels of MSE / variance
    per_channel: dict[str, float]  # RMSE per channel


@dataclass(frozen=True)
class Suggestion:
    effect: str
    params: dict[str, Any]
    fitted: dict[str, dict[str, float]]
    channel: str
    rmse_before: float
    rmse_after: float
    reduction_pct: float  # of the channel's validation RMSE
    total_reduction_pct: float  # of the normalized validation cost, all channels
    z: float  # significance of the gain against the sensor noise (standard errors)
    z_input: float  # ... against the free-run drift the input noise produces
    significant: bool
    identifiable: bool
    refined: bool
    evidence: Evidence
    channels: dict[str, dict[str, float]]
    model: Model
    n_evaluations: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "effect": self.effect,
            "params": self.params,
            "fitted": self.fitted,
            "channel": self.channel,
            "rmse_before": self.rmse_before,
            "rmse_after": self.rmse_after,
            "reduction_pct": self.reduction_pct,
            "total_reduction_pct": self.total_reduction_pct,
            "significance_z": self.z,
            "significance_z_input": self.z_input,
            "above_noise": self.significant,
            "identifiable": self.identifiable,
            "refined": self.refined,
            "evidence": self.evidence.to_dict(),
            "channels": self.channels,
            "simulations": self.n_evaluations,
        }


def score(meas: Measured, pred: Prediction, mask: Any) -> Scored:
    cost, per = 0.0, {}
    for c, s in meas.channels.items():
        m = mask(s.t_s)
        if m.sum() < 8:
            continue
        r = s.y[m] - pred.channels[c].y[m]
        per[c] = float(np.sqrt(np.mean(r**2)))
        cost += float(np.mean(r**2) / max(np.var(s.y[m]), 1e-300))
    return Scored(pred, cost, per)


def significance(meas: Measured, before: Prediction, after: Prediction, mask: Any) -> float:
    """Mean validation gain over the standard error the measured noise gives it (z).

    Per channel, with noise sigma (white, ``noise_std``) on N samples, a change dm of the
    model output moves the mean squared error by 2 mean(noise * dm) by chance alone: a
    standard error of 2 sigma rms(dm) / sqrt(N). Gains and errors are in units of each
    channel's variance and pooled over channels.
    """
    total, var_total = 0.0, 0.0
    for c, s in meas.channels.items():
        m = mask(s.t_s)
        if m.sum() < 8:
            continue
        var = max(float(np.var(s.y[m])), 1e-300)
        r0 = s.y[m] - before.channels[c].y[m]
        r1 = s.y[m] - after.channels[c].y[m]
        total += float(np.mean(r0**2 - r1**2)) / var
        dm = after.channels[c].y[m] - before.channels[c].y[m]
        sigma = noise_std(s.y[m])
        var_total += (2.0 * sigma * float(np.sqrt(np.mean(dm**2))) / var) ** 2 / m.sum()
    if var_total <= 0:
        return math.inf if total > 0 else 0.0
    return total / math.sqrt(var_total)


def perturbed(meas: Measured, model: Model, rng: np.random.Generator) -> Measured:
    """The log's inputs with one more realization of their measured noise."""
    wi = meas.wob_input
    noise = smooth(
        Series(wi.t_s, rng.normal(0.0, meas.wob_input_noise_n, wi.y.size)), meas.wob_smooth_s
    )
    changes: dict[str, Any] = {"wob_input": Series(wi.t_s, wi.y + noise.y)}
    if model.top_boundary == "measured_speed" and meas.top_speed is not None:
        ts = meas.top_speed
        changes["top_speed"] = Series(ts.t_s, ts.y + rng.normal(0.0, noise_std(ts.y), ts.y.size))
    return dataclasses.replace(meas, **changes)


def chance_costs(
    meas: Measured,
    chain: LumpedChain,
    model: Model,
    windows: Windows,
    dt_s: float,
    n: int = N_CHANCE,
    seed: int = 0,
    progress: bool = False,
) -> np.ndarray:
    """Validation costs of the base model under ``n`` input-noise realizations."""
    rng = np.random.default_rng(seed)
    out = []
    with _bar("input noise", n, progress) as bar:
        for _ in range(n):
            pm = perturbed(meas, model, rng)
            out.append(score(meas, predict(chain, model, pm, dt_s), windows.validation).cost)
            bar.update()
    return np.array(out)


def _bar(stage: str, total: int, show: bool) -> tqdm:
    """A progress bar on stderr (``show``, and stderr a terminal)."""
    return tqdm(
        total=total, desc=stage, unit="run", file=sys.stderr, disable=None if show else True
    )


def candidates(model: Model, include: Sequence[str] | None = None) -> list[str]:
    """Registered effects (plug-ins included) that the model does not have; a top-drive
    controller only where the model's top follows a set point (elsewhere it cannot act)."""
    names = EFFECTS.names() if include is None else list(include)
    for n in names:
        EFFECTS.get(n)  # an unknown name is an error naming the close ones
    out = []
    for n in names:
        if n in model.effect_names():
            continue
        if include is None and model.top_boundary != "setpoint":
            cls = EFFECTS.get(n)
            if cls.top_drive_pi is not EffectBase.top_drive_pi:
                continue
        out.append(n)
    return out


def fit_params(effect: str, default: Any, windows: Windows) -> tuple[Param, ...]:
    """The fitted parameters of a candidate: those its ``RANGES`` give a search range, else
    every float (of a plug-in without one), inside its physical range."""
    t_range = (windows.t_start_s, windows.t_end_s)
    cls = EFFECTS.get(effect)
    names = fitted_names(effect)
    if names:
        return tuple(param_for(f"{effect}.{k}", 0.0, t_range, cls) for k in names)
    return tuple(
        param_for(f"{effect}.{k}", v, t_range, cls)
        for k, v in default.params().items()
        if isinstance(v, float)
    )


def _scan(
    effect: str,
    meas: Measured,
    chain: LumpedChain,
    model: Model,
    windows: Windows,
    dt_s: float,
    evidence: Evidence,
) -> Search:
    default = EFFECTS.get(effect)()
    seeded = build_effect(effect, {**default.params(), **evidence.fixed}, "candidate")
    params = fit_params(effect, default, windows)
    starts = [{f"{effect}.{k}": v for k, v in s.items()} for s in evidence.starts]
    return scan(
        meas,
        chain,
        model.with_effect(seeded),
        params,
        windows.fit,
        dt_s,
        windows.t_end_s,
        starts=starts,
    )


def _scan_or_none(
    effect: str,
    meas: Measured,
    chain: LumpedChain,
    model: Model,
    windows: Windows,
    dt_s: float,
    evidence: Evidence,
) -> Search | None:
    try:
        return _scan(effect, meas, chain, model, windows, dt_s, evidence)
    except EXPECTED_ERRORS:
        return None


class _Serial:
    """The executor interface, run in this process."""

    def __enter__(self) -> _Serial:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def map(self, fn: Any, *iterables: Any) -> Any:
        return map(fn, *iterables)


def _pool(jobs: int | None, n_tasks: int) -> Any:
    """Candidates are independent: fitted in ``jobs`` processes (default: up to 2 cores)."""
    n = min(jobs if jobs is not None else min(2, os.cpu_count() or 1), n_tasks)
    return concurrent.futures.ProcessPoolExecutor(max_workers=n) if n > 1 else _Serial()


def _judge(
    effect: str,
    result: FitResult,
    meas: Measured,
    windows: Windows,
    base: Scored,
    chance: np.ndarray,
    evidence: Evidence,
    refined: bool,
) -> Suggestion:
    after = score(meas, result.prediction, windows.validation)
    z = (
        0.0
        if after.cost >= base.cost
        else significance(meas, base.pred, after.pred, windows.validation)
    )
    costs = np.append(chance, base.cost)
    spread = float(np.std(costs, ddof=1))
    z_input = (
        (float(costs.mean()) - after.cost) / spread
        if spread > 0
        else (math.inf if after.cost < base.cost else 0.0)
    )
    reductions = {
        c: 100.0 * (1.0 - after.per_channel[c] / base.per_channel[c])
        for c in base.per_channel
        if base.per_channel[c] > 0
    }
    channel = max(reductions, key=lambda c: reductions[c])
    eff = result.model.effect(effect)
    assert eff is not None
    return Suggestion(
        effect=effect,
        params=dict(eff.params()),
        fitted={
            n.split(".", 1)[1]: {"value": result.values[n], "std": result.std[n]}
            for n in result.names
        },
        channel=channel,
        rmse_before=base.per_channel[channel],
        rmse_after=after.per_channel[channel],
        reduction_pct=reductions[channel],
        total_reduction_pct=100.0 * (1.0 - after.cost / base.cost),
        z=z,
        z_input=z_input,
        significant=refined and z > Z_NOISE and z_input > Z_NOISE,
        identifiable=result.identifiable,
        refined=refined,
        evidence=evidence,
        channels={
            c: {"rmse_before": base.per_channel[c], "rmse_after": after.per_channel[c]}
            for c in base.per_channel
        },
        model=result.model,
        n_evaluations=result.n_evaluations,
    )


@dataclass(frozen=True)
class SuggestReport:
    suggestions: list[Suggestion]  # above the noise, best first
    rejected: list[Suggestion]  # tried, not above the noise
    failed: list[str]  # could not be built or run on this rig/log
    base_validation: Scored
    chance_costs: np.ndarray
    residual_description: dict[str, Any]


def suggest(
    meas: Measured,
    chain: LumpedChain,
    model: Model,
    windows: Windows,
    dt_s: float,
    *,
    base_pred: Prediction | None = None,
    include: Sequence[str] | None = None,
    jobs: int | None = None,
    progress: bool = False,
) -> SuggestReport:
    base_pred = base_pred or predict(chain, model, meas, dt_s)
    base = score(meas, base_pred, windows.validation)
    chance = chance_costs(meas, chain, model, windows, dt_s, progress=progress)
    res = Residuals(meas, base_pred, windows.t_start_s, windows.t_end_s)
    names = candidates(model, include)
    evidence = {name: signature(name, res) for name in names}
    with _pool(jobs, len(names)) as pool, _bar("candidates", len(names), progress) as bar:
        scans = []
        if names:
            jobs_of = zip(
                *[(n, meas, chain, model, windows, dt_s, evidence[n]) for n in names], strict=True
            )
            for sc in pool.map(_scan_or_none, *jobs_of):
                scans.append(sc)
                bar.update()
        failed = [n for n, sc in zip(names, scans, strict=True) if sc is None]
        searches = sorted(
            ((n, sc) for n, sc in zip(names, scans, strict=True) if sc is not None),
            key=lambda item: item[1].cost_best,
        )
        # only the most promising scans are refined by least squares (the simulations are
        # the cost); the rest are judged at their best scan point and never count as found
        top = [sc for _, sc in searches[:REFINE_TOP]]
        bar.reset(total=len(top))
        bar.set_description("refining")
        refined = []
        for r in pool.map(refine, top, [MAX_ITERATIONS] * len(top)) if top else ():
            refined.append(r)
            bar.update()
    results = refined + [unrefined(sc) for _, sc in searches[REFINE_TOP:]]
    tried = [
        _judge(n, r, meas, windows, base, chance, evidence[n], i < REFINE_TOP)
        for i, ((n, _), r) in enumerate(zip(searches, results, strict=True))
    ]
    tried.sort(key=lambda s: -s.total_reduction_pct)
    good = [s for s in tried if s.significant]
    bad = [s for s in tried if not s.significant]
    if not tried and failed:
        raise DiagnosisError(f"no candidate effect could be run: {', '.join(failed)}")
    from twin.diagnose.residual import describe

    return SuggestReport(good, bad, failed, base, chance, describe(res))
