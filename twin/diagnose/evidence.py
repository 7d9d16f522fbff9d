"""Residual signatures: what the residual of the base model looks like, per effect.

Each function reads the residual (measured minus model) of the base model over the analysis
window and returns the signature the issue of a missing effect leaves (seed
003_9ed0fe971ef462ea Ch. 4-5 and seed 002_09bf9b4a8236ce8f Eq. 26-28, 44-45 for the
physics behind each): a low-speed excess for ``stribeck``, a component periodic in the bit
angle for ``bit_lobes``, a TOB-speed loop the model does not enclose for ``hysteresis``, a
torque offset with the sign of rotation for ``borehole_friction``, a step in time for
``formation_change``, a lag of the downhole channels for ``sensor_delay``. A signature
explains a suggestion and seeds its fit; the ranking is by validation error alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twin.diagnose.compare import (
    Prediction,
    dominant_hz,
    loop_area,
    stick_of,
    stick_threshold_rad_s,
)
from twin.diagnose.data import Measured, Series

LOW_SPEED_RAD_S = 2.0  # "residual correlates with bit speed below 2 rad/s"
MAX_LOBES = 8
MAX_LAG_S = 3.0


@dataclass(frozen=True)
class Evidence:
    """What the residual shows for one effect: a sentence, its numbers, and fit seeds."""

    text: str
    values: dict[str, float] = field(default_factory=dict)
    starts: tuple[dict[str, float], ...] = ()
    fixed: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"text": self.text, **{k: _round(v) for k, v in self.values.items()}}


def _round(v: float) -> float:
    return float(f"{v:.4g}") if math.isfinite(v) else v


@dataclass(frozen=True)
class Residuals:
    meas: Measured
    pred: Prediction
    t0_s: float
    t1_s: float

    def pair(self, channel: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        if channel not in self.meas.channels:
            return None
        m = self.meas.channels[channel].within(self.t0_s, self.t1_s)
        p = self.pred.channels[channel].within(self.t0_s, self.t1_s)
        return (m.t_s, m.y, p.y) if m.y.size >= 16 else None

    def torque_channel(self) -> str | None:
        for c in ("tob_nm", "downhole_torque_nm", "surface_torque_nm", "motor_torque_nm"):
            if self.pair(c) is not None:
                return c
        return None

    def at(self, series: Series | None, t: np.ndarray) -> np.ndarray | None:
        return None if series is None else np.interp(t, series.t_s, series.y)


def stribeck(res: Residuals) -> Evidence:
    ch = res.torque_channel() or "omega_bit_rad_s"
    pair = res.pair(ch)
    bit = res.meas.channels.get("omega_bit_rad_s")
    if pair is None or bit is None:
        return Evidence("no bit speed or torque channel to test a low-speed excess")
    t, y, m = pair
    w = np.interp(t, bit.t_s, bit.y)
    low = np.abs(w) < LOW_SPEED_RAD_S
    r2 = (y - m) ** 2
    share_time = float(low.mean())
    share_err = float(r2[low].sum() / max(r2.sum(), 1e-300))
    stick_m = stick_p = math.nan
    if (sm := res.pair("omega_bit_rad_s")) is not None:
        measured, model = Series(sm[0], sm[1]), Series(sm[0], sm[2])
        threshold = stick_threshold_rad_s(measured)
        stick_m = stick_of(measured, threshold).fraction
        stick_p = stick_of(model, threshold).fraction
    return Evidence(
        f"{100 * share_err:.0f} % of the {ch} residual energy falls at bit speeds below "
        f"{LOW_SPEED_RAD_S:g} rad/s ({100 * share_time:.0f} % of the time); stick "
        f"{100 * stick_m:.0f} % measured vs {100 * stick_p:.0f} % in the model",
        {
            "low_speed_error_share": share_err,
            "low_speed_time_share": share_time,
            "stick_fraction_measured": stick_m,
            "stick_fraction_model": stick_p,
        },
        starts=({"delta_mu": 0.05, "omega_s": 2.0}, {"delta_mu": 0.3, "omega_s": 0.5}),
    )


def _angle_fit(t: np.ndarray, r: np.ndarray, phi: np.ndarray) -> tuple[int, float, float, float]:
    """Best number of lobes n: (n, amplitude, phase, share of residual variance)."""
    best = (1, 0.0, 0.0, 0.0)
    var = float(np.var(r)) or 1e-300
    for n in range(1, MAX_LOBES + 1):
        a = np.column_stack([np.sin(n * phi), np.cos(n * phi), np.ones_like(phi)])
        coef, *_ = np.linalg.lstsq(a, r, rcond=None)
        amp = float(math.hypot(coef[0], coef[1]))
        share = 0.5 * amp**2 / var
        if share > best[3]:
            best = (n, amp, float(math.atan2(coef[1], coef[0])), share)
    return best


def bit_lobes(res: Residuals) -> Evidence:
    ch = "wob_n" if res.pair("wob_n") is not None else res.torque_channel()
    if ch is None or res.meas.phi_bit is None:
        return Evidence("no measured bit angle: lobes cannot be tested")
    t, y, m = res.pair(ch)  # type: ignore[misc]
    phi = np.interp(t, res.meas.phi_bit.t_s, res.meas.phi_bit.y)
    n, amp, phase, share = _angle_fit(t, y - m, phi)
    level = float(np.mean(np.abs(m))) or 1e-300
    a = min(amp / level, 0.9)
    return Evidence(
        f"the {ch} residual is periodic in the bit angle at n = {n} per revolution: "
        f"amplitude {100 * a:.1f} % of the mean, {100 * share:.0f} % of the residual variance",
        {"n": float(n), "relative_amplitude": a, "phase_rad": phase, "variance_share": share},
        starts=({"a": max(a, 0.01), "phase_rad": phase},),
        fixed={"n": n},
    )


def hysteresis(res: Residuals) -> Evidence:
    ch = res.torque_channel()
    bit = res.pair("omega_bit_rad_s")
    if ch is None or bit is None:
        return Evidence("no torque and bit speed channels: no TOB-speed loop to compare")
    t, y, m = res.pair(ch)  # type: ignore[misc]
    w_m = np.interp(t, bit[0], bit[1])
    w_p = np.interp(t, bit[0], bit[2])
    # per stick-slip cycle, in units of the box the measured loop spans
    cycles = max(1.0, (t[-1] - t[0]) * dominant_hz(t, w_m))
    span = max(float(np.ptp(w_m) * np.ptp(y)), 1e-300) * cycles
    area_m, area_p = loop_area(w_m, y) / span, loop_area(w_p, m) / span
    # The residual against the acceleration branch term T * tanh(beta2 a) sign(w) seeds
    # beta1 and beta2 (seed 002 Eq. 45).
    acc = np.gradient(_smooth(w_m, t, 0.05), t)
    r = y - m
    best = (0.0, 1.0, 0.0)
    for beta2 in (0.1, 0.3, 1.0, 3.0, 10.0):
        x = m * np.tanh(beta2 * acc) * np.sign(w_m)
        den = float(x @ x)
        if den > 0:
            b1 = float(x @ r) / den
            corr = float(np.corrcoef(x, r)[0, 1]) if np.std(x) > 0 else 0.0
            if corr > best[2]:
                best = (b1, beta2, corr)
    return Evidence(
        f"the measured TOB-bit speed loop encloses {area_m:+.3f} per cycle (normalized "
        f"area), the model's "
        f"{area_p:+.3f}; the {ch} residual correlates with the acceleration branch "
        f"(r = {best[2]:.2f})",
        {
            "loop_area_measured": area_m,
            "loop_area_model": area_p,
            "acceleration_correlation": best[2],
        },
        starts=({"beta1": min(max(best[0], 0.02), 0.9), "beta2": best[1]},),
    )


def _smooth(y: np.ndarray, t: np.ndarray, span_s: float) -> np.ndarray:
    n = max(1, round(span_s / float(np.median(np.diff(t)))))
    return np.convolve(y, np.ones(n) / n, mode="same") if n > 1 else y


def borehole_friction(res: Residuals) -> Evidence:
    sur, dh = res.pair("surface_torque_nm"), res.pair("downhole_torque_nm") or res.pair("tob_nm")
    bit = res.meas.channels.get("omega_bit_rad_s")
    if sur is not None and dh is not None:
        t = sur[0]
        off_m = sur[1] - np.interp(t, dh[0], dh[1])
        off_p = sur[2] - np.interp(t, dh[0], dh[2])
        rot = np.sign(
            np.interp(
                t, res.meas.channels["omega_top_rad_s"].t_s, res.meas.channels["omega_top_rad_s"].y
            )
        )
        excess = float(np.mean((off_m - off_p) * rot))
        return Evidence(
            f"surface minus downhole torque exceeds the model's by {excess:.4g} N·m with the "
            "sign of rotation (string-wall friction between the sensors)",
            {"torque_offset_excess_nm": excess},
        )
    ch = res.torque_channel() or "omega_bit_rad_s"
    pair = res.pair(ch)
    if pair is None or bit is None:
        return Evidence("no torque channels at surface and downhole to compare")
    t, y, m = pair
    rot = np.sign(np.interp(t, bit.t_s, bit.y))
    offset = float(np.mean((y - m) * rot))
    return Evidence(
        f"no surface and downhole torque pair; the {ch} residual has a mean of {offset:.4g} "
        "with the sign of rotation",
        {"signed_offset": offset},
    )


def formation_change(res: Residuals) -> Evidence:
    ch = res.torque_channel() or "omega_bit_rad_s"
    pair = res.pair(ch)
    if pair is None:
        return Evidence("no channel to look for a step")
    t, y, m = pair
    # averaged over a stick-slip cycle, so the cycle itself does not look like steps
    span = float(np.clip(1.0 / max(dominant_hz(t, y), 1e-3), 1.0, 0.25 * (t[-1] - t[0])))
    r = _smooth(y - m, t, span)
    n = r.size
    cs = np.cumsum(r)
    k = np.arange(max(1, int(0.05 * n)), int(0.95 * n))
    left = cs[k - 1] / k
    right = (cs[-1] - cs[k - 1]) / (n - k)
    score = np.abs(right - left) * np.sqrt(k * (n - k) / n)
    i = int(k[np.argmax(score)])
    step = float((cs[-1] - cs[i - 1]) / (n - i) - cs[i - 1] / i)
    level = float(np.mean(np.abs(m))) or 1e-300
    t_step = float(t[i])
    scale = float(np.clip(1.0 + step / level, 0.5, 2.0))
    return Evidence(
        f"the {ch} residual, averaged over {span:.1f} s, steps by {step:+.4g} "
        f"({100 * step / level:+.0f} % of the mean level) at t = {t_step:.1f} s",
        {"t_step_s": t_step, "step": step, "relative_step": step / level},
        starts=({"t": t_step, "mu_scale": scale}, {"t": t_step, "mu_scale": 1.0 / scale}),
    )


def sensor_delay(res: Residuals) -> Evidence:
    pair = res.pair("omega_bit_rad_s") or res.pair(res.torque_channel() or "")
    if pair is None:
        return Evidence("no downhole channel to measure a lag")
    t, y, m = pair
    dt = float(np.median(np.diff(t)))
    tu = np.arange(t[0], t[-1], dt)
    yu, mu = np.interp(tu, t, y) - y.mean(), np.interp(tu, t, m) - m.mean()
    lags = np.arange(0, int(MAX_LAG_S / dt))
    corr = [float(yu[k:] @ mu[: mu.size - k]) / max(mu.size - k, 1) for k in lags]
    k = int(np.argmax(corr))
    lag = float(lags[k] * dt)
    zero = corr[0] / max(float(np.std(yu) * np.std(mu)), 1e-300)
    peak = corr[k] / max(float(np.std(yu) * np.std(mu)), 1e-300)
    return Evidence(
        f"the measured downhole channels lag the model by {lag:.3f} s (correlation "
        f"{zero:.2f} at no lag, {peak:.2f} at the lag); the surface channels do not",
        {"lag_s": lag, "correlation_at_lag": peak, "correlation_at_zero": zero},
        starts=({"delay_s": lag},),
    )


SIGNATURES = {
    "stribeck": stribeck,
    "bit_lobes": bit_lobes,
    "hysteresis": hysteresis,
    "borehole_friction": borehole_friction,
    "formation_change": formation_change,
    "sensor_delay": sensor_delay,
}


def signature(effect: str, res: Residuals) -> Evidence:
    fn = SIGNATURES.get(effect)
    if fn is None:
        return Evidence(
            "no residual signature is defined for this effect; ranked on the validation error alone"
        )
    return fn(res)
