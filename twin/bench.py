"""``twin bench``: speed figures measured side by side in one run.

Simulator: 60 s of the seed 000 string (52 elements) in full stick-slip (model 1 law,
120 rpm, 244.2 kN, from rest). Accuracy is the RMS bit-speed error against the same exact
scheme at a 20x finer step, in % of SRPM. The baseline is ``solve_ivp`` RK45 on the
regularized law (the seeds' integrator), tightened until its error matches ours.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from twin.analysis.modes import natural_frequencies
from twin.data import model_path, rig_path
from twin.physics.model import load_model
from twin.rig import load_rig
from twin.sim.reference import simulate_reference
from twin.sim.simulator import Drive, SimResult, simulate
from twin.units import RAD_S_PER_RPM

SRPM_RPM = 120.0
WOB_N = 244.2e3
DURATION_S = 60.0
DT_S = 0.005
OUTPUT_DT_S = 0.01
RK45_RTOLS = (1e-3, 1e-4, 1e-5, 1e-6)


def _best_time(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _rms_pct(a: SimResult, ref: SimResult) -> float:
    n = min(a.t_s.size, ref.t_s.size)
    if not np.allclose(a.t_s[:n], ref.t_s[:n]):
        raise ValueError("runs are not on one time grid")
    err = a.omega_bit_rad_s[:n] - ref.omega_bit_rad_s[:n]
    return float(np.sqrt(np.mean(err**2)) / (SRPM_RPM * RAD_S_PER_RPM) * 100.0)


def bench_simulator(repeat: int = 3, rk45: bool = True) -> dict[str, Any]:
    chain = load_rig(rig_path("field-5200m"))
    model = load_model(model_path("field-model1"))
    drive = Drive.constant(SRPM_RPM, WOB_N)

    def run(dt: float) -> SimResult:
        return simulate(
            chain,
            model,
            drive,
            duration_s=DURATION_S,
            dt_s=dt,
            start="rest",
            record_every=round(OUTPUT_DT_S / dt),
        )

    wall, ours = _best_time(lambda: run(DT_S), repeat)
    reference = run(DT_S / 20)
    err = _rms_pct(ours, reference)
    rpm = ours.after(DURATION_S - 20).omega_bit_rad_s / RAD_S_PER_RPM
    out: dict[str, Any] = {
        "sim_elements": chain.n_elements,
        "sim_duration_s": DURATION_S,
        "sim_dt_s": DT_S,
        "sim_wall_s": wall,
        "sim_realtime_factor": DURATION_S / wall,
        "sim_rms_error_vs_reference_pct": err,
        "sim_ss_pct": float((rpm.max() - rpm.min()) / (2 * SRPM_RPM) * 100),
    }
    if rk45:
        for rtol in RK45_RTOLS:
            t0 = time.perf_counter()
            base = simulate_reference(
                chain,
                model,
                drive,
                duration_s=DURATION_S,
                start="rest",
                method="RK45",
                rtol=rtol,
                atol=rtol * 1e-2,
                output_dt_s=OUTPUT_DT_S,
            )
            rk_wall = time.perf_counter() - t0
            rk_err = _rms_pct(base, reference)
            out.update(rk45_rtol=rtol, rk45_wall_s=rk_wall, rk45_rms_error_vs_reference_pct=rk_err)
            if rk_err <= err:
                break
        out["sim_speedup_vs_rk45"] = out["rk45_wall_s"] / wall
        out["rk45_matched_accuracy"] = out["rk45_rms_error_vs_reference_pct"] <= err
    return out


def bench_modes(repeat: int = 5) -> dict[str, Any]:
    chain = load_rig(rig_path("field-5200m"))
    wall, _ = _best_time(lambda: natural_frequencies(chain, "free", 6), repeat)
    return {"modes_wall_s": wall, "modes_elements": chain.n_elements}


def run_all(quick: bool = False) -> dict[str, Any]:
    figures: dict[str, Any] = {}
    figures.update(bench_simulator(repeat=1 if quick else 3, rk45=not quick))
    figures.update(bench_modes())
    return figures
