"""Compare: the model driven by the log's inputs against every measured channel.

The drive follows the model's top boundary: ``setpoint`` runs the model's own top drive on
the logged speed set point, ``measured_speed`` imposes the measured surface speed,
``measured_torque`` the measured motor torque; WOB is the applied WOB of the log. Downhole
channels pass through the model's sensor effects, and each model channel is averaged over
the sample interval of its measured channel, as a sampling sensor reports it. Metrics per
channel (seed 003_9ed0fe971ef462ea Table 4.2 and Ch. 4): RMSE, max error, stick-slip
severity measured vs model (over the window and of the typical cycle), stick time fraction
and mean stick duration (with hysteresis, ``twin.analysis.stick_slip``), dominant
frequency, PSD mismatch, and the overlap of the TOB-bit speed loops.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.signal

from twin.analysis.stick_slip import (
    StickPhases,
    cycle_index_pct,
    stick_phases,
    stick_slip_index_pct,
)
from twin.diagnose import DiagnosisError
from twin.diagnose.angle import lock_to_measured_angle
from twin.diagnose.data import DOWNHOLE_CHANNELS, Measured, Series, noise_std
from twin.errors import SimulationError
from twin.generator.sensors import box_average
from twin.physics.model import Model
from twin.rig import LumpedChain
from twin.sim.simulator import Drive, SimResult, simulate

# Bit speeds below this count as stick in the measured and simulated signals alike
# (seed 003 counts stick when the disc speed is about zero; encoders resolve ~0.1 rad/s).
STICK_RAD_S = 0.1
# A first top input below this fraction of the log's median means a start from rest.
START_FRACTION = 0.05


@dataclass(frozen=True)
class Prediction:
    """The model's channels at the measured sample times, and the run behind them."""

    run: SimResult
    channels: dict[str, Series]


def drive_of(model: Model, meas: Measured) -> tuple[Drive, str]:
    """The drive series of a log for a model's top boundary, and the start (rest/steady)."""
    top = {
        "setpoint": meas.setpoint,
        "measured_speed": meas.top_speed,
        "measured_torque": meas.motor_torque,
    }[model.top_boundary]
    if top is None:
        raise DiagnosisError(
            f"{meas.source}: the model's top boundary {model.top_boundary} needs the "
            f"{'speed set point' if model.top_boundary == 'setpoint' else 'surface channel'} "
            "that the log does not carry"
        )
    t = np.union1d(top.t_s, meas.wob_input.t_s)
    t = t[t >= 0.0]
    u = np.interp(t, top.t_s, top.y)
    wob = np.clip(np.interp(t, meas.wob_input.t_s, meas.wob_input.y), 0.0, None)
    # A log that starts while the top drive is still far below its working speed is a start
    # from rest (t = 0 is then the start of the run); otherwise the run starts in steady
    # rotation at the first input.
    from_rest = model.top_boundary == "measured_torque" or abs(u[0]) < START_FRACTION * float(
        np.median(np.abs(u))
    )
    if t[0] > 0.0:
        t = np.concatenate([[0.0], t])
        u = np.concatenate([[0.0 if from_rest else u[0]], u])
        wob = np.concatenate([[wob[0]], wob])
    return Drive.series(t, u, wob), "rest" if from_rest else "steady"


def step_for(meas: Measured) -> float:
    """Simulation step for a log: half its finest sample interval, within 1-10 ms."""
    finest = min(float(np.median(np.diff(s.t_s))) for s in meas.channels.values())
    return float(np.clip(0.5 * finest, 0.001, 0.01))


def predict(
    chain: LumpedChain, model: Model, meas: Measured, dt_s: float, t_end_s: float | None = None
) -> Prediction:
    """Run ``model`` on ``chain`` under the log's inputs; channels at the measured times."""
    drive, start = drive_of(model, meas)
    t_end = meas.t_end_s if t_end_s is None else t_end_s
    try:
        run = simulate(
            chain,
            lock_to_measured_angle(model, meas.phi_bit),
            drive,
            duration_s=t_end + dt_s,
            dt_s=dt_s,
            start=start,
        )
    except SimulationError as err:
        raise DiagnosisError(f"model {model.name} on {meas.source}: {err}") from err
    sim = run.channels()
    downhole = {k: np.asarray(sim[k], dtype=float) for k in DOWNHOLE_CHANNELS}
    downhole = model.sense_downhole(run.t_s, downhole)
    out: dict[str, Series] = {}
    for name, s in meas.channels.items():
        src = downhole[name] if name in downhole else np.asarray(sim[name], dtype=float)
        # a sampled channel reports the mean over its sample interval (anti-alias
        # averaging, and what encoder counts differenced between samples give)
        period = float(np.median(np.diff(s.t_s))) if s.t_s.size > 1 else 0.0
        out[name] = Series(s.t_s, box_average(run.t_s, src, s.t_s, period))
    return Prediction(run, out)


def stick_threshold_rad_s(measured: Series) -> float:
    """The speed below which a bit counts as stuck, in the log and in the model alike:
    ``STICK_RAD_S``, raised to three times the sensor noise of the measured bit speed so
    that noise does not make a turning bit look stuck."""
    return max(STICK_RAD_S, 3.0 * noise_std(measured.y))


def stick_of(s: Series, threshold_rad_s: float) -> StickPhases:
    """The stick phases of a bit-speed series (hysteresis, minimum durations)."""
    return stick_phases(s.t_s, s.y, threshold_rad_s)


def _psd(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    fs = 1.0 / float(np.median(np.diff(t)))
    n = min(y.size, max(16, int(fs * 20.0)))
    return scipy.signal.welch(y - y.mean(), fs=fs, nperseg=n)


def dominant_hz(t: np.ndarray, y: np.ndarray) -> float:
    f, p = _psd(t, y)
    keep = f > 0.05
    return float(f[keep][np.argmax(p[keep])]) if keep.any() else 0.0


def psd_mismatch_db(t: np.ndarray, meas: np.ndarray, model: np.ndarray) -> float:
    """RMS difference of the log-PSDs (dB) over the band holding 99 % of the measured power."""
    f, pm = _psd(t, meas)
    _, ps = _psd(t, model)
    cum = np.cumsum(pm) / max(float(pm.sum()), 1e-300)
    band = (f > 0.0) & (f <= f[min(np.searchsorted(cum, 0.99), f.size - 1)])
    eps = 1e-12 * max(float(pm.max()), 1e-300)
    diff = 10.0 * (np.log10(pm[band] + eps) - np.log10(ps[band] + eps))
    return float(np.sqrt(np.mean(diff**2))) if band.any() else 0.0


def loop_overlap(
    omega_meas: np.ndarray, tob_meas: np.ndarray, omega_model: np.ndarray, tob_model: np.ndarray
) -> float:
    """Overlap (intersection over union) of the TOB-bit speed occupancy of log and model."""
    lo = np.array([min(omega_meas.min(), omega_model.min()), min(tob_meas.min(), tob_model.min())])
    hi = np.array([max(omega_meas.max(), omega_model.max()), max(tob_meas.max(), tob_model.max())])
    bins = [np.linspace(lo[i], hi[i] + 1e-12, 25) for i in range(2)]
    a = np.histogram2d(omega_meas, tob_meas, bins=bins)[0] > 0
    b = np.histogram2d(omega_model, tob_model, bins=bins)[0] > 0
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


def loop_area(omega: np.ndarray, tob: np.ndarray) -> float:
    """Signed area enclosed by the TOB-bit speed path (N·m·rad/s), shoelace over the path."""
    return float(0.5 * np.sum(omega[:-1] * tob[1:] - omega[1:] * tob[:-1]))


def channel_metrics(meas: Series, model: Series) -> dict[str, float]:
    r = meas.y - model.y
    out = {
        "n": int(r.size),
        "rmse": float(np.sqrt(np.mean(r**2))),
        "max_error": float(np.max(np.abs(r))),
        "bias": float(np.mean(r)),
        "std_measured": float(np.std(meas.y)),
        "noise_std": noise_std(meas.y),
        "dominant_hz_measured": dominant_hz(meas.t_s, meas.y),
        "dominant_hz_model": dominant_hz(model.t_s, model.y),
        "psd_mismatch_db": psd_mismatch_db(meas.t_s, meas.y, model.y),
    }
    out["nrmse"] = out["rmse"] / max(out["std_measured"], 1e-12)
    return out


def severity_pct(omega: np.ndarray) -> float:
    """(max - min) / (2 mean) bit speed, in % (seed 000 Eq. 6, mean convention)."""
    mean = float(np.mean(omega))
    return stick_slip_index_pct(omega, mean) if mean > 0 else 0.0


def cycle_severity_pct(s: Series, phases: StickPhases) -> float:
    """The typical cycle's severity (``cycle_index_pct``, mean convention); Eq. 6 over the
    whole window when it holds no complete cycle."""
    mean = float(np.mean(s.y))
    if not mean > 0:
        return 0.0
    typical = cycle_index_pct(s.t_s, s.y, phases, mean)
    return severity_pct(s.y) if typical is None else typical


def metrics(meas: Measured, pred: Prediction, t0_s: float, t1_s: float) -> dict[str, Any]:
    """Per-channel and overall metrics over [t0_s, t1_s]."""
    per: dict[str, Any] = {}
    for name, s in meas.channels.items():
        m, p = s.within(t0_s, t1_s), pred.channels[name].within(t0_s, t1_s)
        if m.y.size >= 8:
            per[name] = channel_metrics(m, p)
    if not per:
        raise DiagnosisError(f"{meas.source}: fewer than 8 samples in the window {t0_s}:{t1_s} s")
    overall: dict[str, Any] = {
        "nrmse_mean": float(np.mean([c["nrmse"] for c in per.values()])),
    }
    if "omega_bit_rad_s" in per:
        m = meas.channels["omega_bit_rad_s"].within(t0_s, t1_s)
        p = pred.channels["omega_bit_rad_s"].within(t0_s, t1_s)
        threshold = stick_threshold_rad_s(m)
        sm, sp = stick_of(m, threshold), stick_of(p, threshold)
        overall.update(
            ss_pct_measured=severity_pct(m.y),
            ss_pct_model=severity_pct(p.y),
            ss_cycle_pct_measured=cycle_severity_pct(m, sm),
            ss_cycle_pct_model=cycle_severity_pct(p, sp),
            stick_fraction_measured=sm.fraction,
            stick_fraction_model=sp.fraction,
            mean_stick_s_measured=sm.mean_duration_s,
            mean_stick_s_model=sp.mean_duration_s,
        )
        tq = (
            "tob_nm"
            if "tob_nm" in per
            else "downhole_torque_nm"
            if "downhole_torque_nm" in per
            else None
        )
        if tq is not None:
            tm = meas.channels[tq].within(t0_s, t1_s)
            tp = pred.channels[tq].within(t0_s, t1_s)
            wm = np.interp(tm.t_s, m.t_s, m.y)
            wp = np.interp(tp.t_s, p.t_s, p.y)
            overall["loop_overlap"] = loop_overlap(wm, tm.y, wp, tp.y)
    return {"channels": per, "overall": overall}
