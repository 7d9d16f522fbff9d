"""Log generator: a truth simulation at a fine step seen through the scenario's sensors.

1. The scenario's rig and truth model (plus the ``--effect`` additions) are simulated under
   its schedule at the scenario's step.
2. Downhole channels pass through the truth model's sensor effects
   (``Model.sense_downhole``, e.g. ``sensor_delay``).
3. Each stream is acquired by its sensor models (``twin.generator.sensors``) and stamped on its own
   clock; the truth topic holds the true bit speed, TOB, WOB and top speed on the true
   clock, at the downhole rate.
4. Everything goes to one MCAP log in time order with the ``rig`` and ``scenario``
   metadata records (the scenario record, ``replay.scenario``, holds the settings and the
   truth model YAML).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from replay import channels as signals
from replay.mcaplog import LIBRARY, LogWriter
from replay.scenario import (
    AddedEffect,
    ChannelRecord,
    ScenarioRecord,
    ScenarioSettings,
    Schedule,
    StreamRecord,
    TruthRecord,
)
from replay.topics import DOWNHOLE, META_RIG, META_SCENARIO, SURFACE, TRUTH
from replay.units import RAD_S_PER_RPM
from twin.data import model_path, rig_path
from twin.errors import GeneratorError
from twin.generator.scenarios import Scenario, scenario
from twin.generator.sensors import (
    Channel,
    StreamSpec,
    kept_after_dropouts,
    measure,
    reported,
    sample_times,
    stamps_ns,
)
from twin.physics.model import Model, build_effect, load_model
from twin.rig import LumpedChain, load_rig, rig_metadata
from twin.sim.simulator import Drive, SimResult, simulate

DEFAULT_T0_NS = 1_704_067_200_000_000_000  # 2024-01-01T00:00:00Z
# what a downhole sensor may see: the model's sensor effects act on these
DOWNHOLE_SOURCES = tuple(src for s in signals.of_topic(DOWNHOLE.name) for src in s.sensed)


@dataclass(frozen=True)
class GenerateSettings:
    scenario: str
    duration_s: float | None = None  # default: the scenario's
    seed: int = 0
    effects: tuple[tuple[str, Mapping[str, Any]], ...] = ()
    surface_hz: float | None = None
    downhole_hz: float | None = None
    t0_ns: int = DEFAULT_T0_NS


@dataclass(frozen=True)
class GenerateReport:
    path: str
    scenario: str
    duration_s: float
    counts: dict[str, int]
    effects: tuple[str, ...]
    simulation_s: float

    def text(self) -> str:
        counts = ", ".join(f"{t} {n}" for t, n in sorted(self.counts.items()))
        eff = ", ".join(self.effects) or "none"
        return (
            f"wrote {self.path}: scenario {self.scenario}, {self.duration_s:g} s, {counts}; "
            f"truth effects: {eff} (simulation {self.simulation_s:.1f} s)"
        )


def parse_effect(text: str) -> tuple[str, dict[str, Any]]:
    """``NAME[:k=v,...]`` to (name, params); integers stay integers."""
    name, _, rest = text.partition(":")
    params: dict[str, Any] = {}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        k, eq, v = item.partition("=")
        if not eq or not k.strip():
            raise GeneratorError(f"--effect {text!r}: {item!r} is not k=v")
        try:
            params[k.strip()] = int(v)
        except ValueError:
            try:
                params[k.strip()] = float(v)
            except ValueError:
                raise GeneratorError(
                    f"--effect {text!r}: {k.strip()} = {v!r} is not a number"
                ) from None
    if not name.strip():
        raise GeneratorError(f"--effect {text!r}: no effect name")
    return name.strip(), params


def truth_model(base: Model, effects: Iterable[tuple[str, Mapping[str, Any]]]) -> Model:
    model = base
    for name, params in effects:
        model = model.with_effect(build_effect(name, dict(params), source="--effect", key=name))
    return model


def _with_rates(sc: Scenario, settings: GenerateSettings) -> Scenario:
    surface = (
        sc.surface
        if settings.surface_hz is None
        else replace(sc.surface, rate_hz=settings.surface_hz)
    )
    downhole = (
        sc.downhole
        if settings.downhole_hz is None
        else replace(sc.downhole, rate_hz=settings.downhole_hz)
    )
    if sc.shared_daq and settings.downhole_hz is None:
        downhole = replace(downhole, rate_hz=surface.rate_hz)
    return replace(sc, surface=surface, downhole=downhole)


def _true_channels(
    res: SimResult,
    chain: LumpedChain,
    setpoint_rad_s: np.ndarray,
    wob_applied_n: np.ndarray,
    sc: Scenario,
) -> dict[str, np.ndarray]:
    t = res.t_s
    phi_top = np.concatenate(
        [[0.0], np.cumsum(0.5 * (res.omega_top_rad_s[1:] + res.omega_top_rad_s[:-1]) * np.diff(t))]
    )
    ch = {k: np.asarray(v, dtype=float) for k, v in res.channels().items() if k != "stick"}
    ch.update(
        phi_top_rad=phi_top,
        setpoint_rad_s=setpoint_rad_s,
        wob_applied_n=wob_applied_n,
    )
    if sc.rop_m_h is not None:
        rop = sc.rop_m_h(wob_applied_n)
        depth = chain.bit_depth_m + np.concatenate(
            [[0.0], np.cumsum(0.5 * (rop[1:] + rop[:-1]) / 3600.0 * np.diff(t))]
        )
        ch.update(rop_m_h=rop, bit_depth_m=depth)
    return ch


def _stream_messages(
    spec: StreamSpec,
    t_fine: np.ndarray,
    truth: dict[str, np.ndarray],
    t: np.ndarray,
    duration_s: float,
    t0_ns: int,
    rng: np.random.Generator,
) -> list[tuple[int, str, dict[str, Any]]]:
    values = measure(spec, t_fine, truth, t, rng)
    keep = kept_after_dropouts(t, spec, duration_s, rng)
    stamps = stamps_ns(spec, t, t0_ns)[keep]
    cols = {f: reported(v[keep]) for f, v in values.items()}
    out = []
    for i, stamp in enumerate(stamps.tolist()):
        fields: dict[str, Any] = {"t_ns": stamp}
        for f, col in cols.items():
            fields[f] = col[i]
        for s in spec.nulls:
            fields[s.field] = None
        out.append((stamp, spec.topic, fields))
    return out


def _truth_messages(
    res: SimResult, t: np.ndarray, t0_ns: int, effect_names: list[str]
) -> list[tuple[int, str, dict[str, Any]]]:
    idx = np.clip(np.searchsorted(res.t_s, t), 0, res.t_s.size - 1)
    bit = reported(res.omega_bit_rad_s[idx] / RAD_S_PER_RPM)
    top = reported(res.omega_top_rad_s[idx] / RAD_S_PER_RPM)
    tob = reported(res.tob_nm[idx])
    wob = reported(res.wob_n[idx])
    stick = res.stick[idx].tolist()
    stamps = (t0_ns + np.round(res.t_s[idx] * 1e9).astype(np.int64)).tolist()
    return [
        (
            s,
            TRUTH.name,
            {
                "t_ns": s,
                "bit_rpm": bit[i],
                "tob_nm": tob[i],
                "wob_n": wob[i],
                "top_rpm": top[i],
                "stick": bool(stick[i]),
                "effects": effect_names,
            },
        )
        for i, s in enumerate(stamps)
    ]


def _acquire(
    sc: Scenario,
    res: SimResult,
    chain: LumpedChain,
    model: Model,
    setpoint_rad_s: np.ndarray,
    wob_applied_n: np.ndarray,
    duration_s: float,
    t0_ns: int,
    seed: int,
) -> list[tuple[int, str, dict[str, Any]]]:
    """All messages of a run, in time order (stable: surface, downhole, truth on ties)."""
    t_fine = res.t_s
    truth = _true_channels(res, chain, setpoint_rad_s, wob_applied_n, sc)
    sensed = model.sense_downhole(t_fine, {k: truth[k] for k in DOWNHOLE_SOURCES})
    rngs = [np.random.default_rng([seed, i]) for i in range(4)]
    t_surface = sample_times(sc.surface, duration_s, rngs[0])
    t_downhole = t_surface if sc.shared_daq else sample_times(sc.downhole, duration_s, rngs[1])
    messages = _stream_messages(sc.surface, t_fine, truth, t_surface, duration_s, t0_ns, rngs[2])
    messages += _stream_messages(
        sc.downhole, t_fine, {**truth, **sensed}, t_downhole, duration_s, t0_ns, rngs[3]
    )
    t_truth = np.arange(1, int(duration_s * sc.downhole.rate_hz) + 1) / sc.downhole.rate_hz
    messages += _truth_messages(res, t_truth, t0_ns, model.effect_names())
    order = {SURFACE.name: 0, DOWNHOLE.name: 1, TRUTH.name: 2}
    messages.sort(key=lambda m: (m[0], order[m[1]]))
    return messages


def _stream_record(s: StreamSpec) -> StreamRecord:
    return StreamRecord(
        rate_hz=s.rate_hz,
        channels={
            c.field: ChannelRecord(c.source, c.noise_std, c.encoder_ticks) for c in s.channels
        },
        not_measured=tuple(n.field for n in s.nulls),
        jitter_s=s.jitter_s,
        interval_spread=s.interval_spread,
        dropout_per_s=s.dropout_per_s,
        dropout_mean_s=s.dropout_mean_s,
        clock_offset_s=s.clock_offset_s,
        clock_drift_ppm=s.clock_drift_ppm,
    )


def _scenario_settings(
    sc: Scenario, settings: GenerateSettings, duration_s: float
) -> ScenarioSettings:
    t, top, wob = sc.schedule(duration_s)
    return ScenarioSettings(
        scenario=sc.name,
        source=sc.source,
        rig=sc.rig,
        generator=LIBRARY,
        duration_s=duration_s,
        seed=settings.seed,
        t0_ns=settings.t0_ns,
        simulation_dt_s=sc.dt_s,
        added_effects=tuple(AddedEffect(n, dict(p)) for n, p in settings.effects),
        schedule=Schedule(tuple(t.tolist()), tuple(top.tolist()), tuple(wob.tolist())),
        shared_daq=sc.shared_daq,
        surface=_stream_record(sc.surface),
        downhole=_stream_record(sc.downhole),
        truth=TruthRecord(sc.downhole.rate_hz, "true time"),
    )


def generate(settings: GenerateSettings, out: str | Path) -> GenerateReport:
    """Write the scenario's log to ``out``."""
    sc = _with_rates(scenario(settings.scenario), settings)
    duration = sc.duration_s if settings.duration_s is None else settings.duration_s
    if not (duration > 0 and math.isfinite(duration)):
        raise GeneratorError(f"--duration must be > 0 s, got {duration!r}")
    chain = load_rig(rig_path(sc.rig))
    model = truth_model(load_model(model_path(sc.model)), settings.effects)
    t_knots, top_rpm, wob_knots = sc.schedule(duration)
    drive = Drive.series(t_knots, top_rpm * RAD_S_PER_RPM, wob_knots)
    dt = min(sc.dt_s, 0.25 / max(sc.surface.rate_hz, sc.downhole.rate_hz))
    started = time.monotonic()
    res = simulate(chain, model, drive, duration_s=duration, dt_s=dt, start="rest")
    sim_s = time.monotonic() - started
    setpoint, wob_applied = drive.sample(res.t_s, "rest")
    messages = _acquire(
        sc, res, chain, model, setpoint, wob_applied, duration, settings.t0_ns, settings.seed
    )
    record = ScenarioRecord(sc.name, _scenario_settings(sc, settings, duration), model.yaml_text())
    with LogWriter(out) as w:
        w.add_metadata(META_RIG, rig_metadata(rig_path(sc.rig)))
        w.add_metadata(META_SCENARIO, record.metadata())
        for _, topic, fields in messages:
            w.write_fields(topic, fields)
        counts = dict(w.counts)
    return GenerateReport(str(out), sc.name, duration, counts, tuple(model.effect_names()), sim_s)


def write_simulation(
    path: str | Path, chain: LumpedChain, model: Model, res: SimResult
) -> dict[str, int]:
    """A simulation run as a log with ideal sensors (no noise) at up to 100 Hz."""
    res = replace(res, t_s=res.t_s - res.t_s[0])
    dt = float(res.t_s[1]) if res.t_s.size > 1 else 0.01
    rate = min(100.0, 1.0 / dt)
    surface = StreamSpec(
        SURFACE.name,
        rate,
        (
            Channel(signals.TOP_SPEED),
            Channel(signals.SURFACE_TORQUE),
            Channel(signals.MOTOR_TORQUE),
            Channel(signals.SURFACE_WOB),  # the applied WOB: the simulated one below
        ),
        nulls=(signals.BIT_DEPTH, signals.ROP),
    )
    downhole = StreamSpec(
        DOWNHOLE.name,
        rate,
        (
            Channel(signals.BIT_SPEED),
            Channel(signals.DOWNHOLE_TORQUE),
            Channel(signals.DOWNHOLE_WOB),
        ),
    )
    duration = float(res.t_s[-1])
    sc = Scenario(
        name="simulate",
        source="twin simulate",
        rig=chain.name,
        model=model.name,
        duration_s=duration,
        dt_s=dt,
        schedule=lambda d: (res.t_s, res.omega_top_rad_s, res.wob_n),
        surface=surface,
        downhole=downhole,
        shared_daq=True,
    )
    messages = _acquire(
        sc, res, chain, model, res.omega_top_rad_s, res.wob_n, duration, DEFAULT_T0_NS, 0
    )
    with LogWriter(path) as w:
        w.add_metadata(META_RIG, rig_metadata(chain.yaml_text()))
        w.add_metadata(
            META_SCENARIO, ScenarioRecord("simulate", None, model.yaml_text()).metadata()
        )
        for _, topic, fields in messages:
            w.write_fields(topic, fields)
        return dict(w.counts)
