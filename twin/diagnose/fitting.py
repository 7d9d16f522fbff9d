"""Gray-box identification: free-run simulation error minimized over rig, law and effect
parameters within physical bounds (seed 003_9ed0fe971ef462ea Ch. 4), scipy ``least_squares``.

Parameters are named ``rig.<key>.<i>`` (a lumped chain's ``inertias``, ``stiffness``,
``damping``, ``ground_damping``, element i), ``law.<param>`` or ``<effect>.<param>``.
Positive parameters are searched on a log scale. The cost is the sum over channels of
the mean squared error divided by the measured variance (each channel counts alike,
whatever its unit), on the samples of the fit window. The uncertainty is the Gauss-Newton
covariance s^2 (J^T J)^-1 at the optimum (s^2 the residual variance, scaled by the ratio of
samples to effectively independent samples of the autocorrelated residual); a fit whose Jacobian
is rank deficient, or whose parameters come out with a relative standard deviation above
``MAX_REL_STD``, is not identifiable (``FitResult.problems`` say why).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize

from twin.diagnose import DiagnosisError
from twin.diagnose.bounds import Param
from twin.diagnose.compare import Prediction, predict
from twin.diagnose.data import Measured
from twin.errors import EXPECTED_ERRORS
from twin.physics.model import Model, build_effect, build_law
from twin.rig import LumpedChain, chain_from_dict

RIG_KEYS = ("inertias", "stiffness", "damping", "ground_damping")
# Refuse when a parameter is not pinned to better than this (1 sigma, relative) ...
MAX_REL_STD = 0.5
# ... or when the scaled Jacobian's smallest singular value is this far below its largest.
MAX_CONDITION = 1e6
# Quantiles of each channel per fit block: the phase-free distribution cost (see refine).
QUANTILES = np.linspace(0.02, 0.98, 25)
GRID_STEP = 0.2  # spacing of the one-parameter scan, as a fraction of the search range
PENALTY = 1e3  # residual of a parameter set the physics refuses (out of its range)


@dataclass(frozen=True)
class FitResult:
    names: tuple[str, ...]
    values: dict[str, float]
    std: dict[str, float]
    cost_fit: float  # sum over channels of MSE / variance on the fit window
    n_evaluations: int
    identifiable: bool
    problems: tuple[str, ...]
    chain: LumpedChain
    model: Model
    prediction: Prediction  # the run of the fitted values over the whole analysis window

    def table(self) -> list[dict[str, Any]]:
        return [
            {
                "name": n,
                "value": self.values[n],
                "std": self.std[n],
                "rel_std": self.std[n] / abs(self.values[n]) if self.values[n] else math.inf,
            }
            for n in self.names
        ]


def _split(name: str) -> tuple[str, str, int | None]:
    parts = name.split(".")
    if parts[0] == "rig":
        if len(parts) != 3 or parts[1] not in RIG_KEYS or not parts[2].isdigit():
            raise DiagnosisError(
                f"parameter {name!r}: a rig parameter is rig.<{'|'.join(RIG_KEYS)}>.<index>"
            )
        return "rig", parts[1], int(parts[2])
    if len(parts) != 2:
        raise DiagnosisError(f"parameter {name!r}: expected law.<param> or <effect>.<param>")
    return parts[0], parts[1], None


def value_of(name: str, chain: LumpedChain, model: Model) -> float:
    owner, key, idx = _split(name)
    if owner == "rig":
        lump = chain.description.get("lumped")
        if lump is None:
            raise DiagnosisError(
                f"parameter {name!r}: only a lumped rig has fittable inertias and springs"
            )
        values = lump.get(key, [0.0] * (len(lump["inertias"]) - (key != "ground_damping")))
        if idx >= len(values):  # type: ignore[operator]
            raise DiagnosisError(f"parameter {name!r}: the rig has {len(values)} {key}")
        return float(values[idx])  # type: ignore[index]
    target = model.law if owner == "law" else model.effect(owner)
    if target is None:
        raise DiagnosisError(
            f"parameter {name!r}: the model has no effect {owner!r} "
            f"(it has {', '.join(model.effect_names()) or 'none'}; add it with twin model add)"
        )
    params = target.params()
    if key not in params or not isinstance(params[key], int | float):
        raise DiagnosisError(
            f"parameter {name!r}: {owner} has no numeric parameter {key!r} "
            f"(it has {', '.join(k for k, v in params.items() if isinstance(v, int | float))})"
        )
    return float(params[key])


def apply(chain: LumpedChain, model: Model, values: dict[str, float]) -> tuple[LumpedChain, Model]:
    """The rig and model with ``values`` set (new objects; inputs unchanged)."""
    rig_updates = {k: v for k, v in values.items() if k.startswith("rig.")}
    if rig_updates:
        d = copy.deepcopy(chain.description)
        lump = d["lumped"]
        for name, v in rig_updates.items():
            _, key, idx = _split(name)
            n = len(lump["inertias"])
            lump.setdefault(key, [0.0] * (n if key == "ground_damping" else n - 1))
            lump[key][idx] = float(v)
        chain = chain_from_dict(d, f"{chain.name} (fitted)")
    grouped: dict[str, dict[str, float]] = {}
    for name, v in values.items():
        owner, key, _ = _split(name)
        if owner != "rig":
            grouped.setdefault(owner, {})[key] = v
    for owner, upd in grouped.items():
        if owner == "law":
            model = model.with_law(build_law(model.law.name, {**model.law.params(), **upd}, "fit"))
        else:
            eff = model.effect(owner)
            if eff is None:
                raise DiagnosisError(f"model has no effect {owner!r}")
            params = {**eff.params(), **upd}
            params = {
                k: (round(v) if isinstance(eff.params()[k], int) else v) for k, v in params.items()
            }
            model = model.with_effect(build_effect(owner, params, "fit"))
    return chain, model


class Objective:
    """Normalized free-run residuals of a rig/model family on a sample mask.

    Each call simulates up to ``t_end_s`` (the whole analysis window, so the run that is
    fitted also gives the validation score); the best run seen is kept.
    """

    def __init__(
        self,
        meas: Measured,
        chain: LumpedChain,
        model: Model,
        params: Sequence[Param],
        mask: Callable[[np.ndarray], np.ndarray],
        dt_s: float,
        t_end_s: float,
        channels: Sequence[str] | None = None,
        blocks: Sequence[tuple[float, float]] = (),
    ) -> None:
        self.meas, self.chain, self.model, self.params = meas, chain, model, tuple(params)
        self.dt_s = dt_s
        self.t_end_s = t_end_s
        self.channels = tuple(channels or meas.channels)
        self.masks = {c: mask(meas.channels[c].t_s) for c in self.channels}
        empty = [c for c, m in self.masks.items() if m.sum() < 8]
        if len(empty) == len(self.channels):
            raise DiagnosisError(f"{meas.source}: fewer than 8 samples in the fit window")
        self.channels = tuple(c for c in self.channels if c not in empty)
        self.scale = {
            c: 1.0
            / (
                max(float(np.std(meas.channels[c].y[self.masks[c]])), 1e-12)
                * math.sqrt(int(self.masks[c].sum()))
            )
            for c in self.channels
        }
        self.blocks = (
            [
                {
                    c: self.masks[c] & (meas.channels[c].t_s >= a) & (meas.channels[c].t_s < b)
                    for c in self.channels
                }
                for a, b in blocks
            ]
            if blocks
            else [self.masks]
        )
        self.mode = "time"
        self.n_evaluations = 0
        self.best: tuple[float, np.ndarray, Prediction] | None = None
        self._cache: dict[bytes, tuple[np.ndarray, np.ndarray, Prediction | None]] = {}

    def build(self, x: np.ndarray) -> tuple[LumpedChain, Model]:
        values = {p.name: p.to_physical(float(v)) for p, v in zip(self.params, x, strict=True)}
        return apply(self.chain, self.model, values)

    def size(self) -> int:
        return int(sum(int(self.masks[c].sum()) for c in self.channels))

    def _quantile_residual(self, pred: Prediction) -> np.ndarray:
        parts = []
        weight = 1.0 / math.sqrt(len(self.blocks) * QUANTILES.size)
        for block in self.blocks:
            for c in self.channels:
                m = block[c]
                if m.sum() < QUANTILES.size:
                    continue
                sd = self.scale[c] * math.sqrt(int(self.masks[c].sum()))
                q = np.quantile(self.meas.channels[c].y[m], QUANTILES)
                qm = np.quantile(pred.channels[c].y[m], QUANTILES)
                parts.append((q - qm) * sd * weight)
        return np.concatenate(parts) if parts else np.zeros(1)

    def _evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = np.asarray(x, dtype=float).tobytes()
        if key in self._cache:
            r_time, r_quant, _ = self._cache[key]
            return r_time, r_quant
        self.n_evaluations += 1
        try:
            chain, model = self.build(x)
            pred = predict(chain, model, self.meas, self.dt_s, self.t_end_s)
        except EXPECTED_ERRORS:
            bad = np.full(self.size(), PENALTY / math.sqrt(self.size()))
            n_q = self._quantile_size()
            self._cache[key] = (bad, np.full(n_q, PENALTY / math.sqrt(n_q)), None)
            return self._cache[key][:2]
        parts = []
        for c in self.channels:
            m = self.masks[c]
            parts.append((self.meas.channels[c].y[m] - pred.channels[c].y[m]) * self.scale[c])
        r_time = np.concatenate(parts)
        r_quant = self._quantile_residual(pred)
        self._quantile_n = r_quant.size
        self._cache[key] = (r_time, r_quant, None)
        cost = float(r_time @ r_time)
        if self.best is None or cost < self.best[0]:
            self.best = (cost, np.array(x, dtype=float), pred)
        return r_time, r_quant

    def effective_samples(self, r: np.ndarray) -> float:
        """Independent samples in a residual vector: per channel N / (1 + 2 sum rho_k),
        the autocorrelations summed up to the first that is not positive (Bartlett)."""
        total, start = 0.0, 0
        for c in self.channels:
            n = int(self.masks[c].sum())
            x = r[start : start + n] - r[start : start + n].mean()
            start += n
            spec = np.fft.rfft(x, 2 * n)
            acov = np.fft.irfft(spec * np.conj(spec))[: n // 2]
            rho = acov[1:] / acov[0] if acov[0] > 0 else np.zeros(0)
            first = np.flatnonzero(rho <= 0.0)
            acf = float(rho[: first[0] if first.size else rho.size].sum())
            total += n / (1.0 + 2.0 * acf)
        return max(total, 1.0)

    def _quantile_size(self) -> int:
        return getattr(self, "_quantile_n", 1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        r_time, r_quant = self._evaluate(x)
        return r_time if self.mode == "time" else r_quant

    def cost(self, x: np.ndarray) -> float:
        r = self(x)
        return float(r @ r)

    def time_cost(self, x: np.ndarray) -> float:
        r = self._evaluate(x)[0]
        return float(r @ r)


def grid_starts(params: Sequence[Param]) -> list[dict[str, float]]:
    """A coarse design over the bounds (in the search scale): five points per parameter
    for one parameter, the centre and the four quarter corners for two or more."""
    if not params:
        return []
    if len(params) == 1:
        fractions = [(0.1 + GRID_STEP * i,) for i in range(5)]
    else:
        fractions = [tuple(0.5 for _ in params)]
        for corner in ((0.25, 0.25), (0.25, 0.75), (0.75, 0.25), (0.75, 0.75)):
            fractions.append(tuple(corner[i % 2] for i in range(len(params))))
    out = []
    for fr in fractions:
        point = {}
        for p, f in zip(params, fr, strict=True):
            lo, hi = p.bounds()
            point[p.name] = p.to_physical(lo + f * (hi - lo))
        out.append(point)
    return out


@dataclass(frozen=True)
class Search:
    """A parameter family on a log and its coarse scan, ready to be refined."""

    objective: Objective
    x_best: np.ndarray
    cost_best: float


def scan(
    meas: Measured,
    chain: LumpedChain,
    model: Model,
    params: Sequence[Param],
    mask: Callable[[np.ndarray], np.ndarray],
    dt_s: float,
    t_end_s: float,
    *,
    starts: Sequence[dict[str, float]] = (),
    grid: bool = True,
    channels: Sequence[str] | None = None,
    blocks: Sequence[tuple[float, float]] = (),
) -> Search:
    """Evaluate the model's current values, ``starts`` and (``grid``) a coarse design on
    the distribution cost (see ``refine``)."""
    obj = Objective(meas, chain, model, params, mask, dt_s, t_end_s, channels, blocks)
    obj.mode = "quantile"
    current = {p.name: value_of(p.name, chain, model) for p in params}
    points = [current, *starts, *(grid_starts(params) if grid else [])]
    lo, hi = _bounds(params)
    xs = []
    for start in points:
        x0 = np.array(
            [
                p.to_internal(min(max(start.get(p.name, current[p.name]), p.lo), p.hi))
                for p in params
            ]
        )
        xs.append(np.clip(x0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo)))
    costs = [obj.cost(x) for x in xs]
    i = int(np.argmin(costs))
    return Search(obj, xs[i], costs[i])


def _bounds(params: Sequence[Param]) -> tuple[np.ndarray, np.ndarray]:
    return np.array([p.bounds()[0] for p in params]), np.array([p.bounds()[1] for p in params])


def refine(
    search: Search, max_iterations: int = 8, stages: Sequence[str] = ("quantile", "time")
) -> FitResult:
    """Least squares (trust region, bounded) from the best point of the scan, in two stages.

    A free run through stick-slip makes the time-domain error rough in the parameters: a
    few percent off, the stick phases fall at other times and the error is as large as far
    off, so a local search stalls. The first stage therefore fits the distribution of each
    channel per fit block (``QUANTILES`` of the samples), which does not depend on the
    phase of the cycles and is smooth; the second refines the time-domain error from there.
    The result is the evaluated point of least time-domain error.
    """
    obj = search.objective
    params = obj.params
    lo, hi = _bounds(params)
    x = search.x_best
    jac = None
    for mode in stages:
        obj.mode = mode
        if mode == "quantile" and len(params) == 1:
            # one parameter: a bounded scalar search (Brent) within a grid step of the best
            # scan point; least squares on a finite-difference Jacobian stalls on the small
            # slopes of the distribution cost
            step = GRID_STEP * (hi[0] - lo[0])
            a, b = max(lo[0], x[0] - step), min(hi[0], x[0] + step)
            found = scipy.optimize.minimize_scalar(
                lambda v: obj.cost(np.array([v])),
                bounds=(a, b),
                method="bounded",
                options={"xatol": 1e-3 * (hi[0] - lo[0]), "maxiter": 2 * max_iterations},
            )
            x = np.array([float(found.x)])
            continue
        res = scipy.optimize.least_squares(
            obj,
            x,
            bounds=(lo, hi),
            x_scale=np.maximum(hi - lo, 1e-9) / 10.0,
            # large relative steps: the cost is rough on small scales (stick timing)
            diff_step=np.full(len(params), 3e-2),
            max_nfev=max_iterations,
            method="trf",
        )
        x, jac = res.x, np.asarray(res.jac)
    return _result(obj, jac)


def fit(
    meas: Measured,
    chain: LumpedChain,
    model: Model,
    params: Sequence[Param],
    mask: Callable[[np.ndarray], np.ndarray],
    dt_s: float,
    t_end_s: float,
    *,
    starts: Sequence[dict[str, float]] = (),
    grid: bool = True,
    max_iterations: int = 8,
    channels: Sequence[str] | None = None,
    blocks: Sequence[tuple[float, float]] = (),
) -> FitResult:
    """Scan, then least squares: the fit of ``params`` on the samples ``mask`` selects."""
    search = scan(
        meas, chain, model, params, mask, dt_s, t_end_s, starts=starts, grid=grid, channels=channels
    )
    return refine(search, max_iterations)


def unrefined(search: Search) -> FitResult:
    """The best scan point as a result (no Jacobian: no uncertainty)."""
    return _result(search.objective, None)


def _result(obj: Objective, jac: np.ndarray | None) -> FitResult:
    assert obj.best is not None
    cost, x, pred = obj.best
    params = obj.params
    p = len(params)
    problems: list[str] = []
    cov = np.full((p, p), np.inf)
    if jac is not None and p:
        m = jac.shape[0]
        # residual variance per (scaled) sample, inflated by the residual's autocorrelation:
        # neighbouring samples of a free-run error are not independent
        r_best = obj._evaluate(x)[0]
        s2 = cost / max(m - p, 1) * m / obj.effective_samples(r_best)
        sv = np.linalg.svd(jac, compute_uv=False)
        if sv[-1] > sv[0] / MAX_CONDITION:
            cov = np.linalg.pinv(jac.T @ jac) * s2
        else:
            problems.append(
                f"the Jacobian is rank deficient (singular values {sv[0]:.3g} .. {sv[-1]:.3g}): "
                "some combination of "
                + ", ".join(q.name for q in params)
                + " does not change the fit"
            )
    values, std = {}, {}
    for i, q in enumerate(params):
        v = q.to_physical(float(x[i]))
        sd_int = math.sqrt(max(float(cov[i, i]), 0.0)) if math.isfinite(cov[i, i]) else math.inf
        sd = v * sd_int if q.log else sd_int
        values[q.name], std[q.name] = v, sd
        if jac is not None and (not math.isfinite(sd) or (v != 0 and sd / abs(v) > MAX_REL_STD)):
            problems.append(f"{q.name} = {v:.4g} +- {sd:.2g}: not determined by the data")
    chain, model = obj.build(x)
    return FitResult(
        names=tuple(q.name for q in params),
        values=values,
        std=std,
        cost_fit=cost,
        n_evaluations=obj.n_evaluations,
        identifiable=jac is not None and not problems,
        problems=tuple(problems),
        chain=chain,
        model=model,
        prediction=pred,
    )
