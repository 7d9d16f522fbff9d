"""The foreign validation corpus: logs of the wave-equation generator, each hiding one
effect (or none, or two) behind the base model an engineer would start from, imported with
the project's CSV importer as any foreign log is. Two rigs: the 5200 m field string of
seed 000 and the PUC-Rio lab rig of seed 003 (its shaft as a wave-equation section).

Seeds 0 and 1 are the *tuning* part (look at them while developing a method); seeds 2-4 are
the *held-out* part, read only by acceptance tests. A seed draws the operating point, the
effect's size and the sensor noise, so no two logs are alike.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from replay.importers.csvfile import import_csv
from twin.errors import WaveSimError
from twin.rig import rig_metadata
from twin.wavesim.bit import (
    BitCurve,
    FieldCurve,
    Formation,
    Hidden,
    Lobes,
    MudDrag,
    WallFriction,
    Weakened,
    WeakeningFriction,
)
from twin.wavesim.export import Acquisition, write_csv
from twin.wavesim.sensors import Channel, Stream
from twin.wavesim.solver import Schedule, TopDrive, simulate
from twin.wavesim.string import load_wave_string

DATA = Path(__file__).resolve().parents[1] / "data"
PARTS = {"tuning": (0, 1), "held-out": (2, 3, 4)}
RPM = math.pi / 30.0
HERE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Setup:
    """A rig of the corpus: its string for the generator, the lumped rig whose record the
    imported logs carry and the base model an engineer would start from (both shipped in
    ``twin/data``), its bit law, top drive, step and how it is drilled and measured."""

    name: str
    wave_rig: Path
    rig: str
    base_model: str
    curve: Callable[[float], BitCurve]  # bit radius (m) -> law
    drive: TopDrive
    dt_s: float
    duration_s: float
    ramp_s: float
    srpm_rpm: tuple[float, float]  # drawn from this range
    wob_n: tuple[float, float]
    stable: tuple[tuple[float, float], tuple[float, float]]  # (srpm, wob) ranges, stable drilling
    kinds: tuple[str, ...]
    formation_t_s: float
    acquisition: Callable[[int], Acquisition]


def field_acquisition(seed: int) -> Acquisition:
    """Sensors of a rig floor: 50 Hz surface with noise 0.5 rpm / 150 N·m, 0.1 rpm encoder
    steps and angle-keeping speed spikes; 50 Hz downhole with 1 rpm / 100 N·m noise on a clock
    0.2-0.5 s off and drifting; the WOB from the hook load with a lag; no set point."""
    rng = np.random.default_rng([11, seed])
    return Acquisition(
        surface=Stream(50.0),
        downhole=Stream(
            50.0, offset_s=float(rng.uniform(0.2, 0.5)), drift_ppm=float(rng.uniform(-50, 50))
        ),
        channels={
            "SRPM": Channel(
                noise_std=0.5 * RPM, quantum=0.1 * RPM, spike_rate_hz=0.05, spike_size=20 * RPM
            ),
            "STOR": Channel(noise_std=150.0, quantum=10.0, dropout=0.002),
            "MTOR": Channel(noise_std=200.0, quantum=10.0),
            "SWOB": Channel(noise_std=1.5e3, quantum=100.0),
            "DRPM": Channel(noise_std=1.0 * RPM),
            "DTOR": Channel(noise_std=100.0),
            "DWOB": Channel(noise_std=1.0e3),
        },
        motor_torque=True,
        hook_lag_s=0.5,
    )


def lab_acquisition(seed: int) -> Acquisition:
    """Sensors of the PUC-Rio rig (seed 003 Sect. 4.3.2): one 41 Hz acquisition for both
    ends, 1000-tick encoders (a tick in a sample interval is 2.46 rpm), the motor torque from
    its current (0.005 N·m), the brake's normal force at the disc (0.5 N); no torque sensor
    on the shaft, no set point."""
    del seed  # one clock and no spikes: nothing to draw
    encoder = Channel(quantum=2 * math.pi / 1000 * 41.0)
    return Acquisition(
        surface=Stream(41.0),
        downhole=Stream(41.0),
        channels={
            "SRPM": encoder,
            "MTOR": Channel(noise_std=0.005),
            "DRPM": encoder,
            "DWOB": Channel(noise_std=0.5),
        },
        motor_torque=True,
        hook_lag_s=0.0,
        omit=("STOR", "SWOB", "DTOR"),
        truth_hz=41.0,
    )


SETUPS = {
    "field": Setup(
        name="field",
        wave_rig=DATA / "rigs" / "field-5200m.yaml",
        rig="field-5200m.yaml",
        base_model="field-model1.yaml",
        curve=lambda radius_m: FieldCurve(),
        drive=TopDrive(),
        # cells of 2 ms travel (6.6 m of steel) resolve the string far beyond 50 Hz
        dt_s=2e-3,
        duration_s=120.0,
        ramp_s=10.0,
        srpm_rpm=(90.0, 110.0),
        wob_n=(140e3, 160e3),
        stable=((150.0, 170.0), (50e3, 60e3)),
        kinds=(
            "none",
            "weakening",
            "lobes",
            "formation",
            "wall",
            "mud",
            "lobes+wall",
            "stable-formation",
        ),
        formation_t_s=60.0,
        acquisition=field_acquisition,
    ),
    "puc": Setup(
        name="puc",
        wave_rig=HERE / "rigs" / "puc-lab-shaft.yaml",
        rig="puc-lab.yaml",
        base_model="puc-lab-model.yaml",
        # seed 003 Table 4.1's Stribeck brake at 50 N, as in puc-lab-model.yaml
        curve=lambda radius_m: WeakeningFriction(radius_m, 0.0911, 0.0256, 8.787),
        # seed 003 Table 2.2's PI voltage loop as a torque loop (see puc-lab-model.yaml)
        drive=TopDrive(kp_nms=10.02, ki_nm=10.69),
        dt_s=2e-4,  # four cells along the shaft
        duration_s=60.0,
        ramp_s=0.5,
        srpm_rpm=(50.0, 60.0),
        wob_n=(45.0, 55.0),
        stable=((100.0, 110.0), (10.0, 12.0)),
        kinds=("none", "weakening", "formation", "mud", "stable-formation"),
        formation_t_s=30.0,
        acquisition=lab_acquisition,
    ),
}


@dataclass(frozen=True)
class Case:
    """One corpus log: what it hides (``truth``: library effect name -> parameters, in the
    names and units of ``twin.physics``), how it is drilled and which base model goes with it."""

    name: str
    seed: int
    setup: Setup
    srpm_rpm: float
    wob_n: float
    hidden: Hidden
    truth: dict[str, dict[str, float]]
    weakening: tuple[float, float] | None = None  # (delta_mu, omega_s_rad_s)

    @property
    def part(self) -> str:
        return next(p for p, seeds in PARTS.items() if self.seed in seeds)

    def manifest(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "part": self.part,
            "seed": self.seed,
            "rig": self.setup.rig,
            "base_model": self.setup.base_model,
            "srpm_rpm": self.srpm_rpm,
            "wob_n": self.wob_n,
            "duration_s": self.setup.duration_s,
            "hidden": self.truth,
        }


def _case(setup: Setup, kind: str, seed: int, length: float) -> Case:
    rng = np.random.default_rng([7, seed, sum(map(ord, setup.name + kind))])
    speeds, wobs = setup.stable if kind == "stable-formation" else (setup.srpm_rpm, setup.wob_n)
    srpm = float(np.round(rng.uniform(*speeds), 1))
    wob = float(rng.uniform(*wobs))
    wob = float(np.round(wob, -2 if wob > 1e3 else 1))
    truth: dict[str, dict[str, float]] = {}
    weak = None
    formation = lobes = wall = mud = None
    if kind == "weakening":
        weak = (float(rng.uniform(0.08, 0.15)), float(rng.uniform(1.0, 3.0)))
        truth["stribeck"] = {"delta_mu": weak[0], "omega_s": weak[1]}
    if kind in ("formation", "stable-formation"):
        scale = float(rng.choice([-1, 1]) * rng.uniform(0.2, 0.3) + 1.0)
        formation = Formation(t_s=setup.formation_t_s, scale=scale)
        truth["formation_change"] = {"t": setup.formation_t_s, "mu_scale": scale}
    if kind in ("lobes", "lobes+wall"):
        lobes = Lobes(n=3, a=float(rng.uniform(0.1, 0.2)))
        truth["bit_lobes"] = {"n": 3, "a": lobes.a}
    if kind in ("wall", "lobes+wall"):
        side = float(rng.uniform(20.0, 60.0))
        top = float(np.round(rng.uniform(0.3, 0.5) * length, -1))
        bottom = top + 0.4 * length
        wall = WallFriction(0.25 * side * 0.07, top, bottom)
        truth["borehole_friction"] = {
            "mu": 0.25,
            "side_force_n_per_m": side,
            "r_contact_m": 0.07,
            "depth_top_m": top,
            "depth_bottom_m": bottom,
        }
    if kind == "mud":
        # a few times seed 004's Couette drag per metre on the field string; on the lab
        # shaft a drag of the order of the disc's bearing damping
        per_m = rng.uniform(0.01, 0.03) if length > 100 else rng.uniform(1e-3, 3e-3)
        mud = MudDrag(float(per_m))
        truth["mud_damping"] = {"c_per_m": mud.beta_nms_per_m}
    return Case(
        name=f"{setup.name}-{kind}-s{seed}",
        seed=seed,
        setup=setup,
        srpm_rpm=srpm,
        wob_n=wob,
        hidden=Hidden(formation=formation, lobes=lobes, wall=wall, mud=mud),
        truth=truth,
        weakening=weak,
    )


def cases(part: str = "all") -> list[Case]:
    """Every case of a part (``tuning``, ``held-out`` or ``all``)."""
    if part not in (*PARTS, "all"):
        raise WaveSimError(f"part must be one of {', '.join(PARTS)}, all; got {part!r}")
    seeds = [s for p, ss in PARTS.items() if part in (p, "all") for s in ss]
    # one read of each rig file, not one per case
    lengths = {name: load_wave_string(setup.wave_rig).length_m for name, setup in SETUPS.items()}
    return [
        _case(setup, kind, seed, lengths[setup.name])
        for setup in SETUPS.values()
        for seed in seeds
        for kind in setup.kinds
    ]


def build_case(case: Case, out_dir: Path, duration_s: float | None = None) -> dict[str, Any]:
    """Simulate, write the CSV and its column map, import to MCAP; the manifest entry."""
    setup = case.setup
    string = load_wave_string(setup.wave_rig)
    curve: BitCurve = setup.curve(string.bit_radius_m)
    if case.weakening is not None:
        curve = Weakened(curve, *case.weakening, radius_m=string.bit_radius_m)
    duration = duration_s or setup.duration_s
    schedule = Schedule((0.0, setup.ramp_s), (0.0, case.srpm_rpm * RPM), (case.wob_n, case.wob_n))
    run = simulate(
        string,
        curve,
        schedule,
        duration_s=duration,
        dt_s=setup.dt_s,
        drive=setup.drive,
        hidden=case.hidden,
    )
    csv_path = out_dir / f"{case.name}.csv"
    map_path = out_dir / f"{case.name}.columns.yaml"
    rows = write_csv(run, setup.acquisition(case.seed), csv_path, map_path, seed=case.seed)
    log = out_dir / f"{case.name}.mcap"
    summary = import_csv(csv_path, map_path, rig_metadata(DATA / "rigs" / setup.rig), log)
    entry = case.manifest() | {"duration_s": duration, "csv_rows": rows, "log": log.name}
    entry["imported"] = {"written": dict(summary.written), "rejected": dict(summary.rejected)}
    return entry


def build(
    out_dir: str | Path,
    selected: Iterable[Case],
    duration_s: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Build ``selected`` cases into ``out_dir`` with a ``corpus.json`` manifest."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    entries = []
    for case in selected:
        if progress:
            progress(case.name)
        entries.append(build_case(case, out, duration_s))
    if not entries:
        raise WaveSimError("no case selected")
    manifest = out / "corpus.json"
    manifest.write_text(json.dumps({"cases": entries}, indent=1), encoding="utf-8")
    return manifest
