"""The foreign validation corpus: logs of the wave-equation generator, each hiding one
effect (or none, or two) behind the base model an engineer would start from, imported with
the project's CSV importer as any foreign log is.

Seeds 0 and 1 are the *tuning* part (look at them while developing a method); seeds 2-4 are
the *held-out* part, read only by acceptance tests. A seed draws the operating point, the
effect's size and the sensor noise, so no two logs are alike.
"""

from __future__ import annotations

import dataclasses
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
    FieldCurve,
    Formation,
    Hidden,
    Lobes,
    MudDrag,
    WallFriction,
    Weakened,
)
from twin.wavesim.export import Acquisition, write_csv
from twin.wavesim.sensors import Channel, Stream
from twin.wavesim.solver import Schedule, TopDrive, simulate
from twin.wavesim.string import load_wave_string

DATA = Path(__file__).resolve().parents[1] / "data"
PARTS = {"tuning": (0, 1), "held-out": (2, 3, 4)}
RPM = math.pi / 30.0
# Wave-equation cells of 2 ms travel (6.6 m of steel) resolve the string far beyond 50 Hz.
DT_S = 2e-3


@dataclass(frozen=True)
class Case:
    """One corpus log: what it hides (``truth``: library effect name -> parameters, in the
    names and units of ``twin.physics``), how it is drilled and which base model goes with it."""

    name: str
    seed: int
    rig: str
    base_model: str
    srpm_rpm: float
    wob_n: float
    duration_s: float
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
            "rig": self.rig,
            "base_model": self.base_model,
            "srpm_rpm": self.srpm_rpm,
            "wob_n": self.wob_n,
            "duration_s": self.duration_s,
            "hidden": self.truth,
        }


def _field(kind: str, seed: int) -> Case:
    rng = np.random.default_rng([7, seed, sum(map(ord, kind))])
    srpm = float(np.round(rng.uniform(90, 110), 1))
    wob = float(np.round(rng.uniform(140e3, 160e3), -2))
    truth: dict[str, dict[str, float]] = {}
    weak = None
    formation = lobes = wall = mud = None
    if kind == "stable-formation":
        srpm, wob = (
            float(np.round(rng.uniform(150, 170), 1)),
            float(np.round(rng.uniform(50e3, 60e3), -2)),
        )
    if kind in ("weakening",):
        weak = (float(rng.uniform(0.08, 0.15)), float(rng.uniform(1.0, 3.0)))
        truth["stribeck"] = {"delta_mu": weak[0], "omega_s": weak[1]}
    if kind in ("formation", "stable-formation"):
        scale = float(rng.choice([-1, 1]) * rng.uniform(0.2, 0.3) + 1.0)
        formation = Formation(t_s=60.0, scale=scale)
        truth["formation_change"] = {"t": 60.0, "mu_scale": scale}
    if kind in ("lobes", "lobes+wall"):
        lobes = Lobes(n=3, a=float(rng.uniform(0.1, 0.2)))
        truth["bit_lobes"] = {"n": 3, "a": lobes.a}
    if kind in ("wall", "lobes+wall"):
        side = float(rng.uniform(20.0, 60.0))
        top = float(np.round(rng.uniform(1500, 2500), -1))
        wall = WallFriction(0.25 * side * 0.07, top, top + 2000.0)
        truth["borehole_friction"] = {
            "mu": 0.25,
            "side_force_n_per_m": side,
            "r_contact_m": 0.07,
            "depth_top_m": top,
            "depth_bottom_m": top + 2000.0,
        }
    if kind == "mud":
        mud = MudDrag(float(rng.uniform(0.01, 0.03)))
        truth["mud_damping"] = {"c_per_m": mud.beta_nms_per_m}
    return Case(
        name=f"field-{kind}-s{seed}",
        seed=seed,
        rig="field-5200m.yaml",
        base_model="field-model1.yaml",
        srpm_rpm=srpm,
        wob_n=wob,
        duration_s=120.0,
        hidden=Hidden(formation=formation, lobes=lobes, wall=wall, mud=mud),
        truth=truth,
        weakening=weak,
    )


KINDS = ("none", "weakening", "lobes", "formation", "wall", "mud", "lobes+wall", "stable-formation")


def cases(part: str = "all") -> list[Case]:
    """Every case of a part (``tuning``, ``held-out`` or ``all``)."""
    if part not in (*PARTS, "all"):
        raise WaveSimError(f"part must be one of {', '.join(PARTS)}, all; got {part!r}")
    seeds = [s for p, ss in PARTS.items() if part in (p, "all") for s in ss]
    return [_field(kind, seed) for seed in seeds for kind in KINDS]


def acquisition(seed: int) -> Acquisition:
    """Sensors as on a rig: 50 Hz surface with noise 0.5 rpm / 150 N·m, 0.1 rpm encoder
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


def build_case(case: Case, out_dir: Path, duration_s: float | None = None) -> dict[str, Any]:
    """Simulate, write the CSV and its column map, import to MCAP; the manifest entry."""
    rig_path = DATA / "rigs" / case.rig
    string = load_wave_string(rig_path)
    curve: Any = FieldCurve()
    if case.weakening is not None:
        curve = Weakened(curve, *case.weakening, radius_m=string.bit_radius_m)
    duration = duration_s or case.duration_s
    schedule = Schedule((0.0, 10.0), (0.0, case.srpm_rpm * RPM), (case.wob_n, case.wob_n))
    run = simulate(
        string,
        curve,
        schedule,
        duration_s=duration,
        dt_s=DT_S,
        drive=TopDrive(),
        hidden=case.hidden,
    )
    csv_path = out_dir / f"{case.name}.csv"
    map_path = out_dir / f"{case.name}.columns.yaml"
    rows = write_csv(run, acquisition(case.seed), csv_path, map_path, seed=case.seed)
    log = out_dir / f"{case.name}.mcap"
    summary = import_csv(csv_path, map_path, rig_metadata(rig_path), log)
    entry = case.manifest() | {"duration_s": duration, "csv_rows": rows, "log": log.name}
    entry["imported"] = {
        k: v for k, v in dataclasses.asdict(summary).items() if k in ("written", "rejected")
    }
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
    manifest.write_text(json.dumps({"dt_s": DT_S, "cases": entries}, indent=1), encoding="utf-8")
    return manifest
