"""Stability maps: the stick-slip index over a grid of (SRPM, WOB)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from replay.units import RAD_S_PER_RPM
from twin.analysis.stick_slip import stick_slip_index_pct
from twin.errors import TwinError
from twin.physics.model import Model, model_from_dict
from twin.rig import LumpedChain, chain_from_dict
from twin.sim.simulator import Drive, simulate


def parse_range(text: str, name: str) -> list[float]:
    """``start:stop:count`` (inclusive, linear) or a single value."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            return [float(parts[0])]
        if len(parts) == 3:
            lo, hi, count = float(parts[0]), float(parts[1]), int(parts[2])
            if count < 1:
                raise ValueError("count must be >= 1")
            return [float(v) for v in np.linspace(lo, hi, count)]
    except ValueError as err:
        raise TwinError(f"--{name} {text!r}: {err}") from err
    raise TwinError(f"--{name} {text!r}: expected START:STOP:COUNT or one value")


@dataclass(frozen=True)
class MapSpec:
    """Everything a worker needs to compute one grid point (picklable, plain data)."""

    rig: dict[str, Any]
    model: dict[str, Any]
    duration_s: float
    window_s: float
    start: str
    dt_s: float


def map_point(spec: MapSpec, srpm_rpm: float, wob_n: float) -> float:
    """SS(%) over the last ``window_s`` of one run."""
    chain = chain_from_dict(spec.rig, "<map rig>")
    model = model_from_dict(spec.model, "<map model>")
    res = simulate(
        chain,
        model,
        Drive.constant(srpm_rpm, wob_n),
        duration_s=spec.duration_s,
        dt_s=spec.dt_s,
        start=spec.start,
        record_every=max(1, round(0.01 / spec.dt_s)),
    )
    window = res.after(spec.duration_s - spec.window_s).omega_bit_rad_s
    return stick_slip_index_pct(window / RAD_S_PER_RPM, srpm_rpm)


@dataclass(frozen=True)
class StabilityMap:
    srpm_rpm: list[float]
    wob_n: list[float]
    ss_pct: list[list[float]]  # rows = WOB, columns = SRPM
    start: str
    duration_s: float
    window_s: float
    rig: dict[str, Any]
    model: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {
            "srpm_rpm": self.srpm_rpm,
            "wob_n": self.wob_n,
            "ss_pct": self.ss_pct,
            "start": self.start,
            "convention": "srpm",
            "duration_s": self.duration_s,
            "window_s": self.window_s,
            "rig": self.rig,
            "model": self.model,
        }

    def value(self, srpm_rpm: float, wob_n: float) -> float:
        i = int(np.argmin(np.abs(np.asarray(self.wob_n) - wob_n)))
        j = int(np.argmin(np.abs(np.asarray(self.srpm_rpm) - srpm_rpm)))
        return self.ss_pct[i][j]


Runner = Callable[[MapSpec, list[tuple[float, float]]], Iterator[float]]


def run_local(
    spec: MapSpec, points: list[tuple[float, float]], workers: int | None = None
) -> Iterator[float]:
    """Grid points in a local process pool, results in grid order."""
    if workers == 1:
        for s, w in points:
            yield map_point(spec, s, w)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        yield from pool.map(map_point, [spec] * len(points), *zip(*points, strict=True))


def run_dask(spec: MapSpec, points: list[tuple[float, float]], scheduler: str) -> Iterator[float]:
    """The same sweep on a Dask distributed cluster (``tcp://HOST:PORT``)."""
    try:
        from distributed import Client
    except ImportError as err:
        raise TwinError(
            "--scheduler needs the scale extra: pip install 'drill-twin[scale]'"
        ) from err
    try:
        client = Client(scheduler, timeout=10)
    except OSError as err:
        raise TwinError(f"cannot reach the Dask scheduler at {scheduler}: {err}") from err
    with client:
        futures = client.map(
            map_point,
            [spec] * len(points),
            [p[0] for p in points],
            [p[1] for p in points],
            pure=False,
        )
        for fut in futures:
            yield float(fut.result())


def stability_map(
    chain: LumpedChain,
    model: Model,
    srpm_rpm: Iterable[float],
    wob_n: Iterable[float],
    *,
    duration_s: float = 60.0,
    window_s: float | None = None,
    start: str = "rest",
    dt_s: float = 0.005,
    runner: Runner | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> StabilityMap:
    """SS(%) over the grid (rows = WOB, columns = SRPM) from ``start``."""
    srpm = [float(s) for s in srpm_rpm]
    wob = [float(w) for w in wob_n]
    if not srpm or not wob or min(srpm) <= 0 or min(wob) < 0:
        raise TwinError("stability map needs SRPM > 0 and WOB >= 0 values")
    window = window_s if window_s is not None else min(20.0, 0.5 * duration_s)
    if not 0 < window <= duration_s or not math.isfinite(window):
        raise TwinError(f"window {window} s must lie within the run of {duration_s} s")
    spec = MapSpec(chain.description, model.to_dict(), duration_s, window, start, dt_s)
    points = [(s, w) for w in wob for s in srpm]
    values: list[float] = []
    for v in (runner or run_local)(spec, points):
        values.append(v)
        if progress:
            progress(len(values), len(points))
    grid = [values[i * len(srpm) : (i + 1) * len(srpm)] for i in range(len(wob))]
    return StabilityMap(
        srpm, wob, grid, start, duration_s, window, chain.description, model.to_dict()
    )
