"""A generated run as an acquisition system would hand it over: one CSV in oilfield units
(rpm, kN·m, kN), each stream stamped by its own clock (empty cells where a stream has no
sample), and the column map that ``twin import csv`` reads it with."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from twin.errors import WaveSimError
from twin.wavesim.sensors import Channel, Stream, first_order_lag
from twin.wavesim.solver import Run

RPM_PER_RAD_S = 30.0 / math.pi

# CSV column -> (topic.field, unit, Run channel, factor from SI to the unit)
COLUMNS: dict[str, tuple[str, str, str, float]] = {
    "SRPM": ("surface.rpm", "rpm", "top_rad_s", RPM_PER_RAD_S),
    "STOR": ("surface.torque", "kN*m", "surface_torque_nm", 1e-3),
    "MTOR": ("surface.motor_torque", "kN*m", "motor_torque_nm", 1e-3),
    "SWOB": ("surface.wob", "kN", "hook_wob_n", 1e-3),
    "DRPM": ("downhole.rpm", "rpm", "bit_rad_s", RPM_PER_RAD_S),
    "DTOR": ("downhole.torque", "kN*m", "downhole_torque_nm", 1e-3),
    "DWOB": ("downhole.wob", "kN", "wob_n", 1e-3),
    "BRPM_TRUE": ("truth.bit_rpm", "rpm", "bit_rad_s", RPM_PER_RAD_S),
    "TOB_TRUE": ("truth.tob", "kN*m", "tob_nm", 1e-3),
    "WOB_TRUE": ("truth.wob", "kN", "wob_n", 1e-3),
    "TRPM_TRUE": ("truth.top_rpm", "rpm", "top_rad_s", RPM_PER_RAD_S),
}
STREAMS = {"surface": ("SRPM", "STOR", "MTOR", "SWOB"), "downhole": ("DRPM", "DTOR", "DWOB")}
TRUTH = ("BRPM_TRUE", "TOB_TRUE", "WOB_TRUE", "TRPM_TRUE")


@dataclass(frozen=True)
class Acquisition:
    """What the rig records: the surface and downhole streams (None: not recorded), each
    channel's imperfections by CSV column (missing: a clean channel), whether the motor
    torque is logged, the hook-load lag of the surface WOB, the truth stream's rate and
    the columns the rig does not measure."""

    surface: Stream = field(default_factory=lambda: Stream(50.0))
    downhole: Stream | None = field(default_factory=lambda: Stream(50.0))
    channels: dict[str, Channel] = field(default_factory=dict)
    motor_torque: bool = False
    hook_lag_s: float = 0.5
    truth_hz: float = 50.0
    omit: tuple[str, ...] = ()  # columns the rig does not measure

    def __post_init__(self) -> None:
        unknown = sorted((set(self.channels) | set(self.omit)) - set(COLUMNS))
        if unknown:
            raise WaveSimError(f"no such channel {', '.join(unknown)}; known: {', '.join(COLUMNS)}")


def write_csv(run: Run, acq: Acquisition, csv_path: Path, map_path: Path, seed: int) -> int:
    """Write the run's CSV and column map; returns the number of data rows."""
    rng = np.random.default_rng(seed)
    si = {
        "top_rad_s": run.top_rad_s,
        "surface_torque_nm": run.surface_torque_nm,
        "motor_torque_nm": run.motor_torque_nm,
        "hook_wob_n": first_order_lag(run.t_s, run.wob_n, acq.hook_lag_s),
        "bit_rad_s": run.bit_rad_s,
        "downhole_torque_nm": run.downhole_torque_nm,
        "wob_n": run.wob_n,
        "tob_nm": run.tob_nm,
    }
    rows: dict[float, dict[str, str]] = {}
    used: list[str] = []

    def put(stream: Stream, columns: tuple[str, ...], noisy: bool) -> None:
        stamps, values = stream.sample(run.t_s, {c: si[COLUMNS[c][2]] for c in columns})
        for col in columns:
            x = values[col]
            if noisy and col in acq.channels:
                x = acq.channels[col].apply(x, stream.rate_hz, rng)
            # six significant digits (below any sensor's resolution); round-off near
            # zero written as 0, and + 0.0 turns -0 into 0
            x = x * COLUMNS[col][3]
            x = np.where(np.abs(x) < 1e-9, 0.0, x) + 0.0
            for t, v in zip(stamps.tolist(), x.tolist(), strict=True):
                if not math.isnan(v):
                    rows.setdefault(round(t, 6), {})[col] = f"{v:.6g}"
            used.append(col)

    def measured(stream: str) -> tuple[str, ...]:
        return tuple(
            c for c in STREAMS[stream] if c not in acq.omit and (acq.motor_torque or c != "MTOR")
        )

    put(acq.surface, measured("surface"), True)
    if acq.downhole is not None:
        put(acq.downhole, measured("downhole"), True)
    put(Stream(acq.truth_hz), TRUTH, False)
    header = ["t_s", *used]
    with csv_path.open("w", encoding="utf-8") as fh:
        fh.write(",".join(header) + "\n")
        for t in sorted(rows):
            cells = rows[t]
            fh.write(",".join([f"{t:.6f}", *(cells.get(c, "") for c in used)]) + "\n")
    mapping: dict[str, dict[str, str]] = {"time": {"column": "t_s", "unit": "s"}}
    for col in used:
        mapping[COLUMNS[col][0]] = {"column": col, "unit": COLUMNS[col][1]}
    map_path.write_text(yaml.safe_dump(mapping, sort_keys=False), encoding="utf-8")
    return len(rows)
