"""What is left: a description of the residual, and an optional ARX residual model.

The residual model (seed 003_9ed0fe971ef462ea Ch. 5: a gray-box model plus an ARX model of
its error) predicts each channel's residual from the model's own output and the surface
input, y_r[k] = c + sum_j b_j . u[k-j], j < NB, fitted on the fit window by least squares
and run as a simulation (never the measured residual) on the validation window. The
autoregressive part is left out (na = 0): fitted by equation error, its poles sit next to
the unit circle and the simulated residual then runs away. It is not physics: it shows how
much of the error is predictable from the inputs at all, i.e. how much is left for a
physical effect to explain. It never counts as a found effect.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from twin.diagnose.compare import Prediction, dominant_hz
from twin.diagnose.data import Measured
from twin.diagnose.evidence import LOW_SPEED_RAD_S, Residuals
from twin.diagnose.windows import Windows

NB = 25  # input lags of the residual model (0.5 s at ARX_RATE_HZ)
RIDGE = 1e-3  # relative ridge weight of the least-squares fit
ARX_RATE_HZ = 50.0  # resampled rate of the ARX model (keeps its memory in seconds)


def describe(res: Residuals) -> dict[str, Any]:
    """Per channel: residual RMS, dominant frequency, and what it correlates with."""
    out: dict[str, Any] = {}
    bit = res.meas.channels.get("omega_bit_rad_s")
    for c in res.meas.channels:
        pair = res.pair(c)
        if pair is None:
            continue
        t, y, m = pair
        r = y - m
        d: dict[str, Any] = {"rms": float(np.sqrt(np.mean(r**2))), "dominant_hz": dominant_hz(t, r)}
        regressors: dict[str, np.ndarray] = {"time": t, "model_output": m}
        if bit is not None:
            w = np.interp(t, bit.t_s, bit.y)
            regressors["bit_speed"] = w
            regressors[f"bit_speed_below_{LOW_SPEED_RAD_S:g}_rad_s"] = (
                np.abs(w) < LOW_SPEED_RAD_S
            ).astype(float)
            regressors["bit_acceleration"] = np.gradient(w, t)
        if "wob_n" in res.meas.channels:
            regressors["wob"] = np.interp(t, res.meas.wob_input.t_s, res.meas.wob_input.y)
        corr = {}
        for k, x in regressors.items():
            if np.std(x) > 0 and np.std(r) > 0:
                corr[k] = float(np.corrcoef(x, r)[0, 1])
        d["correlation"] = corr
        out[c] = d
    return out


def _lagged(u: np.ndarray) -> np.ndarray:
    """Rows [1, u[k], u[k-1], ..., u[k-NB+1]] for k = NB-1 .. n-1."""
    n = u.shape[0]
    cols = [np.ones(n - NB + 1)]
    for j in range(NB):
        cols.extend(u[NB - 1 - j : n - j].T)
    return np.column_stack(cols)


def arx_residual(meas: Measured, pred: Prediction, windows: Windows) -> dict[str, Any]:
    """Fit the ARX residual model per channel; validation RMSE of model and model + ARX."""
    t = np.arange(windows.t_start_s, windows.t_end_s, 1.0 / ARX_RATE_HZ)
    top = meas.setpoint or meas.top_speed
    out: dict[str, Any] = {"label": "non-physical (ARX on the residual)", "channels": {}}
    fit_m, val_m = windows.fit(t), windows.validation(t)
    for c, s in meas.channels.items():
        y = np.interp(t, s.t_s, s.y) - np.interp(t, pred.channels[c].t_s, pred.channels[c].y)
        inputs = [np.interp(t, pred.channels[c].t_s, pred.channels[c].y)]
        if top is not None:
            inputs.append(np.interp(t, top.t_s, top.y))
        u = np.column_stack(inputs)
        u = (u - u.mean(axis=0)) / np.maximum(u.std(axis=0), 1e-12)
        phi = _lagged(u)
        rows = fit_m[NB - 1 :]
        if rows.sum() < 4 * phi.shape[1]:
            continue
        a, b = phi[rows], y[NB - 1 :][rows]
        # ridge: neighbouring lags of smooth inputs are nearly collinear
        gram = a.T @ a
        ridge = RIDGE * np.trace(gram) / gram.shape[0]
        theta = np.linalg.solve(gram + ridge * np.eye(gram.shape[0]), a.T @ b)
        y_hat = np.concatenate([np.zeros(NB - 1), phi @ theta])
        before = float(np.sqrt(np.mean(y[val_m] ** 2)))
        after = float(np.sqrt(np.mean((y - y_hat)[val_m] ** 2)))
        out["channels"][c] = {
            "rmse_model": before,
            "rmse_model_plus_arx": after,
            "reduction_pct": 100.0 * (1.0 - after / before) if before > 0 else 0.0,
        }
    return out
