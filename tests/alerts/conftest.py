"""Shared helpers of the alert tests: logs generated once per session, and in-process
simulated streams for long false-alarm runs."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from replay.codec import Message
from replay.units import RAD_S_PER_RPM
from twin.data import model_path, rig_path
from twin.generator import GenerateSettings, generate
from twin.physics.model import load_model
from twin.rig import load_rig
from twin.sim.simulator import Drive, simulate

T0_NS = 1_704_067_200_000_000_000


@pytest.fixture(scope="session")
def make_log(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """``make_log(scenario, seed=, effects=(...))``: a generated MCAP log, cached by settings."""
    cache: dict[tuple[str, int, str, float | None], Path] = {}
    root = tmp_path_factory.mktemp("alert-logs")

    def make(
        scenario: str, seed: int = 0, effects: tuple = (), duration_s: float | None = None
    ) -> Path:
        k = (scenario, seed, repr(effects), duration_s)
        if k not in cache:
            path = root / f"{scenario}-{seed}-{len(cache)}.mcap"
            generate(
                GenerateSettings(scenario, duration_s=duration_s, seed=seed, effects=effects),
                path,
            )
            cache[k] = path
        return cache[k]

    return make


def simulated_messages(
    t_knots_s: list[float],
    top_rpm: list[float],
    wob_n: list[float],
    duration_s: float,
    seed: int = 0,
    rate_hz: float = 50.0,
    surface_hz: float = 10.0,
) -> list[Message]:
    """Aberdeen rig (seed 003 Ch. 6) under a set-point schedule, seen as validated surface
    and downhole messages with sensor noise, in time order (no MCAP: long runs stay fast)."""
    chain = load_rig(rig_path("aberdeen-lab"))
    model = load_model(model_path("aberdeen-lab-model"))
    drive = Drive.series(
        np.array(t_knots_s), np.array(top_rpm) * RAD_S_PER_RPM, np.array(wob_n, dtype=float)
    )
    dt = 0.01
    res = simulate(
        chain,
        model,
        drive,
        duration_s=duration_s,
        dt_s=dt,
        start="rest",
        record_every=round(1 / (rate_hz * dt)),
    )
    rng = np.random.default_rng(seed)
    n = res.t_s.size
    bit = res.omega_bit_rad_s / RAD_S_PER_RPM + rng.normal(0, 0.5, n)
    tob = res.tob_nm + rng.normal(0, 0.02, n)
    wob = res.wob_n + rng.normal(0, 2.0, n)
    setpoint, _ = drive.sample(res.t_s, "rest")
    top = res.omega_top_rad_s / RAD_S_PER_RPM
    every = max(1, round(rate_hz / surface_hz))
    out: list[Message] = []
    for i in range(1, n):
        t_ns = T0_NS + round(float(res.t_s[i]) * 1e9)
        if i % every == 0:
            out.append(
                Message(
                    "surface",
                    t_ns,
                    {
                        "t_ns": t_ns,
                        "rpm": float(top[i]),
                        "setpoint_rpm": float(setpoint[i] / RAD_S_PER_RPM),
                        "torque_nm": None,
                        "wob_n": None,
                        "bit_depth_m": None,
                        "rop_m_h": None,
                    },
                )
            )
        out.append(
            Message(
                "downhole",
                t_ns + 1,
                {
                    "t_ns": t_ns + 1,
                    "rpm": float(bit[i]),
                    "torque_nm": float(tob[i]),
                    "wob_n": max(0.0, float(wob[i])),
                },
            )
        )
    return out


@pytest.fixture(scope="session")
def simulate_streams() -> Callable[..., list[Message]]:
    return simulated_messages
