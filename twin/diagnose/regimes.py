"""Where the model fails: the time windows and operating regimes that carry the error.

The error of a sample is its squared residual divided by the channel's variance over the
analysis window, so every channel weighs alike; a window's or regime's share is its part of
the summed error of all channels. Regimes are read from the measured signals:

* ``stick``: inside a stick phase of the measured bit speed (``compare.stick_of``);
  ``slip``: the bit turning faster than the top drive by more than 10 % (the release after
  a stick); ``low_speed``: otherwise below ``LOW_SPEED_RAD_S``;
* ``high_wob``: applied WOB in the top quarter of the log's range;
* ``after_setpoint_step``: within ``AFTER_S`` of a change of the logged speed set point by
  more than 5 % of its range within 1 s;
* ``after_formation_change``: within ``AFTER_S`` after the model's formation change, or
  after the largest step of the residual when the model has none.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from twin.diagnose.compare import Prediction, stick_of, stick_threshold_rad_s
from twin.diagnose.data import Measured
from twin.diagnose.evidence import LOW_SPEED_RAD_S, Residuals, formation_change
from twin.physics.model import Model

N_BINS = 40  # time bins over the analysis window
MAX_WINDOWS = 5
AFTER_S = 5.0
REGIMES = (
    "stick",
    "slip",
    "low_speed",
    "high_wob",
    "after_setpoint_step",
    "after_formation_change",
)


@dataclass(frozen=True)
class ErrorSamples:
    t_s: np.ndarray
    err: np.ndarray  # normalized squared residual, all channels pooled


def error_samples(meas: Measured, pred: Prediction, t0_s: float, t1_s: float) -> ErrorSamples:
    ts, es = [], []
    for c, s in meas.channels.items():
        keep = (s.t_s >= t0_s) & (s.t_s <= t1_s)
        if keep.sum() < 8:
            continue
        y = s.y[keep]
        r = y - pred.channels[c].y[keep]
        ts.append(s.t_s[keep])
        es.append(r**2 / max(float(np.var(y)), 1e-300) / keep.sum())
    t = np.concatenate(ts)
    order = np.argsort(t)
    return ErrorSamples(t[order], np.concatenate(es)[order])


def regime_masks(
    meas: Measured, model: Model, res: Residuals, t: np.ndarray
) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    bit = meas.channels.get("omega_bit_rad_s")
    top = meas.setpoint or meas.top_speed
    if bit is not None:
        w = np.abs(np.interp(t, bit.t_s, bit.y))
        out["stick"] = stick_of(bit, stick_threshold_rad_s(bit)).mask(t)
        if top is not None:
            out["slip"] = (w > 1.1 * np.abs(np.interp(t, top.t_s, top.y))) & ~out["stick"]
        out["low_speed"] = (w < LOW_SPEED_RAD_S) & ~out["stick"]
    wob = np.interp(t, meas.wob_input.t_s, meas.wob_input.y)
    lo, hi = float(meas.wob_input.y.min()), float(meas.wob_input.y.max())
    if hi > lo:
        out["high_wob"] = wob > lo + 0.75 * (hi - lo)
    sp = meas.setpoint  # a measured top speed is no set point: it moves with the string
    if sp is not None and np.ptp(sp.y) > 0:
        grid = np.arange(t.min(), t.max(), 0.1)
        u = np.interp(grid, sp.t_s, sp.y)
        jumps = np.flatnonzero(np.abs(u[10:] - u[:-10]) > 0.05 * np.ptp(sp.y)) + 10
        steps = grid[jumps] if jumps.size else np.zeros(0)
        out["after_setpoint_step"] = _after(t, steps)
    fc = model.effect("formation_change")
    t_change = (
        float(fc.params()["t"]) if fc is not None else formation_change(res).values.get("t_step_s")
    )
    if t_change is not None:
        out["after_formation_change"] = _after(t, np.array([t_change]))
    return out


def _after(t: np.ndarray, events: np.ndarray) -> np.ndarray:
    mask = np.zeros(t.size, dtype=bool)
    for e in events:
        mask |= (t >= e) & (t < e + AFTER_S)
    return mask


def where_it_fails(
    meas: Measured, model: Model, pred: Prediction, t0_s: float, t1_s: float
) -> dict[str, Any]:
    """``failures`` (time windows, each with its dominant regime) and per-regime shares."""
    es = error_samples(meas, pred, t0_s, t1_s)
    total = float(es.err.sum()) or 1e-300
    res = Residuals(meas, pred, t0_s, t1_s)
    masks = regime_masks(meas, model, res, es.t_s)
    regimes = []
    for name in REGIMES:
        if name in masks:
            m = masks[name]
            regimes.append(
                {
                    "regime": name,
                    "share_of_time": float(m.mean()),
                    "share_of_error": float(es.err[m].sum() / total),
                }
            )
    edges = np.linspace(t0_s, t1_s, N_BINS + 1)
    idx = np.clip(np.searchsorted(edges, es.t_s, side="right") - 1, 0, N_BINS - 1)
    share = np.bincount(idx, weights=es.err, minlength=N_BINS) / total
    # the worst bins, merged with adjacent bins, until half the error is covered
    windows: list[dict[str, Any]] = []
    taken = np.zeros(N_BINS, dtype=bool)
    for b in np.argsort(share)[::-1]:
        if len(windows) >= MAX_WINDOWS or sum(w["share_of_error"] for w in windows) >= 0.5:
            break
        if taken[b]:
            continue
        lo = hi = int(b)
        while lo > 0 and not taken[lo - 1] and share[lo - 1] >= 0.5 * share[b]:
            lo -= 1
        while hi < N_BINS - 1 and not taken[hi + 1] and share[hi + 1] >= 0.5 * share[b]:
            hi += 1
        taken[lo : hi + 1] = True
        inside = (es.t_s >= edges[lo]) & (es.t_s < edges[hi + 1])
        dominant = "any"
        if masks:
            err_by = {k: float(es.err[inside & m].sum()) for k, m in masks.items()}
            time_by = {
                k: float(m[inside].mean()) if inside.any() else 0.0 for k, m in masks.items()
            }
            dominant = max(err_by, key=lambda k: err_by[k]) if max(err_by.values()) > 0 else "any"
            if time_by.get(dominant, 0.0) == 0.0:
                dominant = "any"
        windows.append(
            {
                "t_start": float(edges[lo]),
                "t_end": float(edges[hi + 1]),
                "regime": dominant,
                "share_of_error": float(share[lo : hi + 1].sum()),
            }
        )
    windows.sort(key=lambda w: -w["share_of_error"])
    return {
        "failures": windows,
        "regimes": regimes,
        "bin_edges_s": edges.tolist(),
        "bin_share": share.tolist(),
    }
