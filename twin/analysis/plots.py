"""Plots of runs and maps (matplotlib, no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from replay.units import RAD_S_PER_RPM
from twin.analysis.stability import StabilityMap
from twin.sim.simulator import SimResult


def plot_run(res: SimResult, path: str | Path, title: str = "") -> Path:
    """Speeds, torques and the TOB-bit speed plane of one run."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), constrained_layout=True)
    axes[0].plot(res.t_s, res.omega_top_rad_s / RAD_S_PER_RPM, label="top (surface)")
    axes[0].plot(res.t_s, res.omega_bit_rad_s / RAD_S_PER_RPM, label="bit")
    axes[0].set(xlabel="time (s)", ylabel="speed (rpm)", title=title or "Torsional response")
    axes[0].legend(loc="upper right")
    axes[1].plot(res.t_s, res.surface_torque_nm / 1e3, label="surface torque")
    axes[1].plot(res.t_s, res.tob_nm / 1e3, label="torque on bit")
    axes[1].set(xlabel="time (s)", ylabel="torque (kN·m)")
    axes[1].legend(loc="upper right")
    axes[2].plot(res.omega_bit_rad_s / RAD_S_PER_RPM, res.tob_nm / 1e3, lw=0.6)
    axes[2].set(xlabel="bit speed (rpm)", ylabel="torque on bit (kN·m)")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def plot_map(smap: StabilityMap, path: str | Path, title: str = "") -> Path:
    """SS(%) over (SRPM, WOB), clipped at 200 %."""
    fig, ax = plt.subplots(figsize=(8, 6), constrained_layout=True)
    ss = np.clip(np.asarray(smap.ss_pct), 0.0, 200.0)
    mesh = ax.pcolormesh(
        smap.srpm_rpm,
        np.asarray(smap.wob_n) / 1e3,
        ss,
        shading="nearest",
        cmap="viridis",
        vmin=0.0,
        vmax=200.0,
    )
    fig.colorbar(mesh, ax=ax, label="stick-slip index SS (%)")
    ax.set(
        xlabel="surface speed (rpm)",
        ylabel="WOB (kN)",
        title=title or f"Stability map (start: {smap.start})",
    )
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)
