"""Scenarios of the log generator: rig, truth model, operating schedule and acquisition,
with their numbers from the seed documents (see each rig and model YAML for the tables).

A schedule gives the knots of piecewise-linear set points over a run: top speed (rpm)
and WOB (N) at the given times (s); the simulator interpolates between them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from replay.channels import (
    BIT_DEPTH,
    BIT_SPEED,
    DOWNHOLE_TORQUE,
    DOWNHOLE_WOB,
    MOTOR_TORQUE,
    ROP,
    SETPOINT,
    SURFACE_TORQUE,
    SURFACE_WOB,
    TOP_SPEED,
)
from replay.topics import DOWNHOLE, SURFACE
from replay.units import to_si
from twin.errors import GeneratorError
from twin.generator.sensors import Channel, StreamSpec

LBF_N = to_si(1.0, "force_pound", "N")
KN = 1e3

Schedule = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str  # where the numbers come from
    rig: str  # rig YAML shipped in twin/data/rigs
    model: str  # truth model YAML shipped in twin/data/models
    duration_s: float
    dt_s: float  # simulation step
    schedule: Schedule
    surface: StreamSpec
    downhole: StreamSpec
    shared_daq: bool = False  # one DAQ samples both streams at the same instants
    rop_m_h: Callable[[np.ndarray], np.ndarray] | None = None  # ROP from the applied WOB


def _steps(
    levels: list[tuple[float, float]], duration_s: float, ramp_s: float, start_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Knots of (rpm, WOB) levels: a ramp from rest to the first level over ``start_s``, then
    each level held for an equal part of the rest of the run, reached over ``ramp_s``."""
    part = (duration_s - start_s) / len(levels)
    ramp = min(ramp_s, part / 4)
    t, top, wob = [0.0], [0.0], [levels[0][1]]
    for i, (rpm, w) in enumerate(levels):
        t += [start_s + i * part + (ramp if i else 0.0), start_s + (i + 1) * part]
        top += [rpm, rpm]
        wob += [w, w]
    return np.array(t), np.array(top), np.array(wob)


def _field_schedule(duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Seed 000: 120 rpm; WOB samples of 191 kN (sample 1) then 245 kN (sample 2).
    ramp, half, step = min(10.0, 0.2 * duration_s), 0.5 * duration_s, min(5.0, 0.1 * duration_s)
    t = np.array([0.0, ramp, half, half + step, duration_s])
    return t, np.array([0.0, 120.0, 120.0, 120.0, 120.0]), np.array([191, 191, 191, 245, 245]) * KN


def _snl_schedule(duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Seed 002 Table 3.1/3.4: rigid configuration, 80/120/160 rpm, WOB 1500-5000 lbf.
    wobs = [1500.0 + 500.0 * i for i in range(8)]
    levels = [(rpm, w * LBF_N) for rpm in (80.0, 120.0, 160.0) for w in wobs]
    return _steps(levels, duration_s, ramp_s=0.5, start_s=1.0)


def _puc_schedule(duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Seed 003 Ch. 3/4: reference 55 rpm (5.76 rad/s), normal force 50 down to 10 N.
    levels = [(55.0, n) for n in (50.0, 40.0, 30.0, 20.0, 10.0)]
    return _steps(levels, duration_s, ramp_s=0.5, start_s=0.1)


def _aberdeen_schedule(duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Seed 003 Ch. 6 (Fig. 6.7): top speed 13.5, 27, 40.5, 54 rpm.
    levels = [(rpm, 220.0) for rpm in (13.5, 27.0, 40.5, 54.0)]
    return _steps(levels, duration_s, ramp_s=1.0, start_s=2.0)


def _aberdeen_onoff_schedule(duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Aberdeen rig (seed 003 Ch. 6): 54 rpm is stable and 20 rpm stick-slips (Fig. 6.7
    # range). Stable, a WOB step 220 -> 260 N, stick-slip, stable again; 1 s ramps.
    d = duration_s / 120.0
    t = np.array([0.0, 2.0, 25 * d, 25 * d + 1, 50 * d, 50 * d + 1, 80 * d, 80 * d + 1])
    top = np.array([0.0, 54.0, 54.0, 54.0, 54.0, 20.0, 20.0, 54.0])
    wob = np.array([220.0, 220.0, 220.0, 260.0, 260.0, 260.0, 260.0, 260.0])
    return np.append(t, max(duration_s, t[-1] + 1)), np.append(top, 54.0), np.append(wob, 260.0)


# Seed 002 Table 3.3 (4-blade, rigid, 80 rpm): ROP (ft/h) against WOB (lbf).
_SNL_WOB_LBF = np.array([1511, 2012, 2514, 3014, 3518, 4014, 4509, 5017], dtype=float)
_SNL_ROP_FT_H = np.array([0.71, 2.01, 3.89, 7.44, 13.51, 21.82, 29.10, 35.19])


def _snl_rop(wob_n: np.ndarray) -> np.ndarray:
    return np.interp(wob_n / LBF_N, _SNL_WOB_LBF, _SNL_ROP_FT_H) * 0.3048


def _field_rop(wob_n: np.ndarray) -> np.ndarray:
    return np.full_like(wob_n, 10.0)  # not in seed 000: a typical 10 m/h


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            name="field",
            source="seed 000_51bd42a042b0634d: 5200 m well, 120 rpm, WOB 191 and 245 kN, "
            "50 Hz downhole sub (Sect. 2, Table 1, Eq. 5)",
            rig="field-5200m",
            model="field-model1",
            duration_s=120.0,
            dt_s=0.005,
            schedule=_field_schedule,
            rop_m_h=_field_rop,
            surface=StreamSpec(
                SURFACE.name,
                rate_hz=10.0,
                channels=(
                    Channel(TOP_SPEED, 0.5),
                    Channel(SETPOINT),
                    Channel(SURFACE_TORQUE, 250.0),
                    Channel(SURFACE_WOB, 2.0 * KN),
                    Channel(BIT_DEPTH, 0.005),
                    Channel(ROP, 0.3),
                ),
                jitter_s=0.002,
                dropout_per_s=1 / 600,
                dropout_mean_s=1.0,
            ),
            downhole=StreamSpec(
                DOWNHOLE.name,
                rate_hz=50.0,
                channels=(
                    Channel(BIT_SPEED, 1.0),
                    Channel(DOWNHOLE_TORQUE, 150.0),
                    Channel(DOWNHOLE_WOB, 2.0 * KN),
                ),
                jitter_s=0.0002,
                dropout_per_s=1 / 30,
                dropout_mean_s=2.0,
                clock_offset_s=0.35,
                clock_drift_ppm=20.0,
            ),
        ),
        Scenario(
            name="snl-lab",
            source="seed 002_09bf9b4a8236ce8f: Sandia HRDF rigid rig (Table 3.12), 80/120/160 rpm, "
            "WOB 1500-5000 lbf (Tables 3.1, 3.3), 512 Hz acquisition, Huang fit (Table 3.15)",
            rig="snl-lab",
            model="snl-lab-model",
            duration_s=72.0,
            dt_s=1 / 2048,
            schedule=_snl_schedule,
            rop_m_h=_snl_rop,
            shared_daq=True,
            surface=StreamSpec(
                SURFACE.name,
                rate_hz=512.0,
                channels=(
                    Channel(TOP_SPEED, 0.2),
                    Channel(SETPOINT),
                    Channel(SURFACE_TORQUE, 1.0, sees="motor_torque_nm"),
                    Channel(SURFACE_WOB, 20.0),
                    Channel(BIT_DEPTH, 1e-4),
                    Channel(ROP, 0.01),
                ),
            ),
            downhole=StreamSpec(
                DOWNHOLE.name,
                rate_hz=512.0,
                channels=(
                    Channel(BIT_SPEED, 0.2),
                    Channel(DOWNHOLE_TORQUE, 1.0, sees="tob_nm"),
                    Channel(DOWNHOLE_WOB, 20.0),
                ),
            ),
        ),
        Scenario(
            name="puc-lab",
            source="seed 003_9ed0fe971ef462ea: PUC-Rio rig, 2 inertias + DC motor with PI "
            "(Tables 2.1, 2.2, 4.1), 55 rpm, normal force 10-50 N, 1000-tick encoders, "
            "DAQ at 38.46-43.48 Hz (Sect. 4.3.2)",
            rig="puc-lab",
            model="puc-lab-model",
            duration_s=100.0,
            dt_s=0.001,
            schedule=_puc_schedule,
            shared_daq=True,
            surface=StreamSpec(
                SURFACE.name,
                rate_hz=40.97,
                interval_spread=0.0612,
                channels=(
                    Channel(TOP_SPEED, encoder_ticks=1000),
                    Channel(SETPOINT),
                    Channel(MOTOR_TORQUE, 0.005),
                ),
                nulls=(SURFACE_TORQUE, SURFACE_WOB, BIT_DEPTH, ROP),
            ),
            downhole=StreamSpec(
                DOWNHOLE.name,
                rate_hz=40.97,
                channels=(
                    Channel(BIT_SPEED, encoder_ticks=1000),
                    Channel(DOWNHOLE_WOB, 0.5),
                ),
                nulls=(DOWNHOLE_TORQUE,),
            ),
        ),
        Scenario(
            name="aberdeen-lab",
            source="seed 003_9ed0fe971ef462ea Ch. 6: Aberdeen rig, hub + BHA (Tables 6.1, 6.2), "
            "top speed sweep 13.5-54 rpm (Fig. 6.7), quadrature encoders top and bit (1000 lines "
            "decoded x4 assumed), dynamometer WOB/TOB, DAQ rate not given (100 Hz assumed)",
            rig="aberdeen-lab",
            model="aberdeen-lab-model",
            duration_s=120.0,
            dt_s=0.002,
            schedule=_aberdeen_schedule,
            shared_daq=True,
            surface=StreamSpec(
                SURFACE.name,
                rate_hz=100.0,
                channels=(
                    Channel(TOP_SPEED, encoder_ticks=4000),
                    Channel(SETPOINT),
                ),
                nulls=(SURFACE_TORQUE, SURFACE_WOB, BIT_DEPTH, ROP),
            ),
            downhole=StreamSpec(
                DOWNHOLE.name,
                rate_hz=100.0,
                channels=(
                    Channel(BIT_SPEED, encoder_ticks=4000),
                    Channel(DOWNHOLE_TORQUE, 0.02, sees="tob_nm"),
                    Channel(DOWNHOLE_WOB, 2.0),
                ),
            ),
        ),
    )
}


SCENARIOS["aberdeen-onoff"] = replace(
    SCENARIOS["aberdeen-lab"],
    name="aberdeen-onoff",
    source="seed 003_9ed0fe971ef462ea Ch. 6 (aberdeen-lab) with a set-point schedule: "
    "stable at 54 rpm, WOB step 220 -> 260 N at 25/120 of the run, stick-slip at 20 rpm "
    "from 50/120, stable at 54 rpm from 80/120",
    schedule=_aberdeen_onoff_schedule,
)


def scenario(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        raise GeneratorError(
            f"unknown scenario {name!r} (known: {', '.join(sorted(SCENARIOS))})"
        ) from None
