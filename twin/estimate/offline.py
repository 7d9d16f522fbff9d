"""``twin estimate`` over an MCAP log: the same estimator as the live service, fed in log
order (the order a replay publishes), with an optional score against a reference: the
log's ``truth`` topic (a generated log) or, for a surface-only run of a measured log, the
withheld downhole stream. Every score comes with the naive baselines on the same samples.

The log's ``scenario`` record, when present, documents its acquisition; the filter takes
from it what a deployment knows of its sensors: the noise of each channel (and encoder
resolution) and the downhole tool's clock offset and drift against the surface clock. A
log that does not document the tool's clock (an import) has its offset measured from the
data (``twin.estimate.clock``) unless it is given.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from replay.channels import (
    BIT_SPEED,
    DOWNHOLE_TORQUE,
    DOWNHOLE_WOB,
    TOP_SPEED,
    from_clock,
    modelled,
    top_speed_reference_rpm,
)
from replay.checked import CheckedLog, check_log, open_checked
from replay.codec import Message
from replay.mcaplog import Log, LogWriter
from replay.noise import MIN_SAMPLES as NOISE_MIN_SAMPLES
from replay.noise import white_noise_std
from replay.scenario import ScenarioSettings, scenario_of
from replay.topics import (
    BIT_STATE,
    BIT_STATE_SMOOTHED,
    DOWNHOLE,
    HEALTH,
    IMPORT_CLOCK,
    META_IMPORT,
    ONE_TIME_AXIS,
    SURFACE,
    TRUTH,
)
from twin.analysis.modes import natural_frequencies
from twin.estimate import EstimationError
from twin.estimate.clock import ClockFit, fit_offset, search_half_range_s
from twin.estimate.config import SCORE_SKIP_S, FilterConfig
from twin.estimate.estimator import Estimator
from twin.estimate.intake import surface_clock_s
from twin.estimate.messages import bit_state_fields, health_fields, smoothed_fields
from twin.estimate.output import BitEstimate
from twin.estimate.smoother import SmoothedEstimate
from twin.gaps import Gap
from twin.physics.model import Model
from twin.rig import LumpedChain, parse_rig

SERVICE = "twin-estimate"


def chain_of_log(log: Log) -> LumpedChain:
    rec = log.metadata.get("rig")
    if not rec or "text" not in rec:
        raise EstimationError(f"{log.path}: no rig record in the log; pass --rig RIG.yaml")
    return parse_rig(rec["text"], f"{log.path} (rig record)")


def sensor_settings(settings: ScenarioSettings) -> dict[str, Any]:
    """FilterConfig fields from a scenario's settings: channel noise and clocks."""
    noise: dict[str, float] = {}
    for stream in (SURFACE.name, DOWNHOLE.name):
        spec = settings.stream(stream)
        rate = float(spec.rate_hz)
        for sig in modelled(stream):
            ch = spec.channels.get(sig.field)
            if ch is None:
                continue
            std = sig.to_si(float(ch.noise_std))
            ticks = ch.encoder_ticks_per_rev
            if ticks and rate > 0:
                # speed from counts differenced over one period: two uniform roundings
                std = math.hypot(std, 2 * math.pi / float(ticks) * rate / math.sqrt(6.0))
            noise[sig.wire] = std
    down = settings.stream(DOWNHOLE.name)
    return {
        "noise": noise,
        "downhole_clock_offset_s": float(down.clock_offset_s),
        "downhole_clock_drift_ppm": float(down.clock_drift_ppm),
    }


def documented_sensors(log: Log) -> ScenarioSettings | None:
    """How the log was measured, when its scenario record says it."""
    rec = scenario_of(log)
    return None if rec is None else rec.settings


def config_for_log(log: Log | CheckedLog, base: FilterConfig) -> FilterConfig:
    """``base`` with what the log says of its sensors: its scenario record's noise and
    clocks, else each measured channel's noise read off its record (``replay.noise``)."""
    settings = documented_sensors(log.log if isinstance(log, CheckedLog) else log)
    if settings is None:
        return replace(base, noise={**measured_noise(_checked(log)), **base.noise})
    return with_sensor_settings(base, settings)


def measured_noise(log: CheckedLog) -> dict[str, float]:
    """The white noise (SI) of every modelled channel that has enough readings in the
    log's accepted messages, keyed by its wire name."""
    noise: dict[str, float] = {}
    for stream in (SURFACE.name, DOWNHOLE.name):
        rows = [e.msg for e in log.of_topic(stream)]
        for sig in modelled(stream):
            values = [m.get(sig.field) for m in rows]
            values = [v for v in values if v is not None]
            if len(values) >= NOISE_MIN_SAMPLES:
                std = white_noise_std(values, f"{log.path}: {sig.wire}")
                noise[sig.wire] = sig.to_si(std)
    return noise


def with_sensor_settings(base: FilterConfig, settings: ScenarioSettings) -> FilterConfig:
    """``base`` with the scenario's channel noise and downhole clock where it sets none."""
    found = sensor_settings(settings)
    noise = {**found["noise"], **base.noise}
    return replace(
        base,
        noise=noise,
        downhole_clock_offset_s=base.downhole_clock_offset_s or found["downhole_clock_offset_s"],
        downhole_clock_drift_ppm=base.downhole_clock_drift_ppm or found["downhole_clock_drift_ppm"],
    )


@dataclass(frozen=True)
class Run:
    estimates: tuple[BitEstimate, ...]
    smoothed: tuple[SmoothedEstimate, ...]
    counters: Mapping[str, int]
    decoder_counts: Mapping[str, Mapping[str, int]]
    resolved: bool
    smoother_lag_s: float
    gaps: tuple[Gap, ...] = ()  # every restart after a pause in the data
    t0_ns: int = 0  # the filter's start, the origin of the gaps' times
    log_t0_ns: int = 0  # the log's t0 (replay.checked), the origin of its tables' t_s

    def gap_report(self) -> dict[str, Any]:
        """The gaps for a JSON output: count and spans (s from the filter's start)."""
        return {"gaps": len(self.gaps), "gap_spans": [g.to_dict(self.t0_ns) for g in self.gaps]}


def _checked(log: Log | CheckedLog) -> CheckedLog:
    return log if isinstance(log, CheckedLog) else check_log(log)


def run_log(
    log: Log | CheckedLog,
    model: Model,
    config: FilterConfig,
    chain: LumpedChain | None = None,
    out: str | Path | None = None,
    span_s: float | None = None,
) -> Run:
    """Estimate over a log in publication order (its accepted messages, ``replay.checked``),
    or over its first ``span_s`` from the first surface sample; optionally write the
    estimates."""
    checked = _checked(log)
    chain = chain or chain_of_log(checked.log)
    est = Estimator(chain, model, config)
    estimates: list[BitEstimate] = []
    smoothed: list[SmoothedEstimate] = []
    gaps: list[Gap] = []
    entries = checked.of_topic(SURFACE.name, DOWNHOLE.name)
    if span_s is not None:
        first = checked.of_topic(SURFACE.name)[0].msg.t_ns
        entries = [e for e in entries if e.msg.t_ns - first <= span_s * 1e9]
    for e in entries:
        step = est.push(e.msg)
        estimates += step.estimates
        smoothed += step.smoothed
        gaps += step.gaps
    step = est.finish()
    estimates += step.estimates
    smoothed += step.smoothed
    gaps += step.gaps
    if not estimates:
        raise EstimationError(
            f"{checked.path}: no estimate: {no_estimate_reason(est.counters, config)}"
        )
    resolved = est.filter.resolves(est.state)
    if out is not None:
        _write(out, checked, est, estimates, smoothed, resolved)
    return Run(
        tuple(estimates),
        tuple(smoothed),
        dict(est.counters),
        checked.counts,
        resolved,
        est.smoother_lag_s,
        tuple(gaps),
        est.state.t0_ns or 0,
        checked.t0_ns,
    )


def run_messages(
    estimates: Sequence[BitEstimate], smoothed: Sequence[SmoothedEstimate], model_name: str
) -> list[tuple[str, dict[str, Any]]]:
    """``(topic, fields)`` of the run's ``bit_state`` and ``bit_state_smoothed`` messages in
    the order ``--out`` writes them: by time, the filter's before the smoother's."""
    rows = [(e.t_ns, 0, BIT_STATE.name, bit_state_fields(e, model_name)) for e in estimates]
    rows += [(s.t_ns, 1, BIT_STATE_SMOOTHED.name, smoothed_fields(s, model_name)) for s in smoothed]
    rows.sort(key=lambda r: (r[0], r[1]))
    return [(topic, fields) for _, _, topic, fields in rows]


def _write(
    out: str | Path,
    checked: CheckedLog,
    est: Estimator,
    estimates: Sequence[BitEstimate],
    smoothed: Sequence[SmoothedEstimate],
    resolved: bool,
) -> None:
    log = checked.log
    name = est.model.name
    with LogWriter(out) as w:
        for key in ("rig", "scenario"):
            if key in log.metadata:
                w.add_metadata(key, log.metadata[key])
        w.add_metadata("model", {"name": name, "text": est.model.yaml_text()})
        for topic, fields in run_messages(estimates, smoothed, name):
            w.write_fields(topic, fields)
        if estimates:
            w.write_fields(
                HEALTH.name,
                health_fields(
                    SERVICE,
                    estimates[-1].t_ns,
                    est.counters,
                    checked.counts,
                    resolved,
                    est.filter.travel_s,
                    est.state.surface_interval_s,
                    finished=True,
                ),
            )


# ----------------------------------------------------------------------- scoring


TRUTH_REFERENCE = "truth"
DOWNHOLE_REFERENCE = "downhole (withheld)"


@dataclass(frozen=True)
class Reference:
    """What the estimates are scored against, on the surface clock: bit speed (rpm) and
    torque on bit (N·m, NaN where not measured) at ``t_ns``."""

    name: str
    t_ns: np.ndarray
    bit_rpm: np.ndarray
    tob_nm: np.ndarray

    def covers(self, t_ns: np.ndarray) -> np.ndarray:
        """Where the reference has data: between two of its samples at most
        ``REFERENCE_GAP`` median intervals apart (a downhole outage is not interpolated)."""
        if self.t_ns.size < 2:
            return np.zeros(t_ns.shape, dtype=bool)
        steps = np.diff(self.t_ns)
        i = np.searchsorted(self.t_ns, t_ns)
        inside = (i > 0) & (i < self.t_ns.size)
        ok = np.zeros(t_ns.shape, dtype=bool)
        ok[inside] = steps[i[inside] - 1] <= REFERENCE_GAP * np.median(steps)
        return ok


REFERENCE_GAP = 3.0


def reference(log: CheckedLog, config: FilterConfig, t0_ns: int) -> Reference:
    """The log's ``truth`` topic; else, when the run withholds the downhole stream, that
    stream (bit speed and downhole torque, its clock mapped to the surface's as the filter
    maps it from its start ``t0_ns``); else an error that says which reference is missing."""
    rows = [e.msg for e in log.of_topic(TRUTH.name)]
    if rows:
        t = np.array([r["t_ns"] for r in rows], dtype=np.int64)
        bit = np.array([r["bit_rpm"] for r in rows], dtype=float)
        tob = [math.nan if r["tob_nm"] is None else r["tob_nm"] for r in rows]
        return Reference(TRUTH_REFERENCE, t, bit, np.array(tob, dtype=float))
    downhole = [
        e.msg for e in log.of_topic(DOWNHOLE.name) if e.msg.get(BIT_SPEED.field) is not None
    ]
    if not downhole:
        raise EstimationError(
            f"{log.path}: nothing to score against: no {TRUTH.name} topic and no downhole "
            f"{BIT_SPEED.field}"
        )
    if config.use_downhole:
        raise EstimationError(
            f"{log.path}: no {TRUTH.name} topic to score against; the downhole stream is a "
            "reference only for a run that does not see it: give --no-downhole to score the "
            "surface-only estimate against it"
        )
    t_own = np.array([m.t_ns for m in downhole], dtype=np.int64)
    t_s = surface_clock_s(DOWNHOLE.name, t_own, t0_ns, config)
    torque = [m.get(DOWNHOLE_TORQUE.field) for m in downhole]
    return Reference(
        DOWNHOLE_REFERENCE,
        t0_ns + np.round(t_s * 1e9).astype(np.int64),
        np.array([m[BIT_SPEED.field] for m in downhole], dtype=float),
        np.array([math.nan if v is None else v for v in torque], dtype=float),
    )


def _srpm(log: CheckedLog) -> float:
    vals = [top_speed_reference_rpm(e.msg.fields) for e in log.of_topic(SURFACE.name)]
    n = len(vals)
    tail = np.array(vals[n // 10 :], dtype=float)  # past the start-up ramp
    return float(np.mean(np.abs(tail))) if tail.size else math.nan


def _at(t_ns: np.ndarray, at_ns: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` (sampled at ``at_ns``) at ``t_ns``, linearly interpolated."""
    return np.interp((t_ns - at_ns[0]) / 1e9, (at_ns - at_ns[0]) / 1e9, values)


def _rmse(err: np.ndarray, srpm: float) -> dict[str, float | int]:
    out: dict[str, float | int] = {"n": int(err.size)}
    if err.size:
        rmse = float(np.sqrt(np.mean(err**2)))
        out["bit_rpm_rmse"] = rmse
        out["bit_rpm_rmse_pct_of_srpm"] = 100.0 * rmse / srpm
    return out


def _metrics(
    t_ns: np.ndarray,
    bit: np.ndarray,
    std: np.ndarray,
    tob: np.ndarray,
    tob_std: np.ndarray,
    ref: Reference,
    srpm: float,
) -> dict[str, float | int]:
    err = bit - _at(t_ns, ref.t_ns, ref.bit_rpm)
    out = _rmse(err, srpm)
    if not err.size:
        return out
    out["coverage_2sigma"] = float(np.mean(np.abs(err) <= 2.0 * std))
    ref_tob = _at(t_ns, ref.t_ns, ref.tob_nm)
    ok = np.isfinite(ref_tob)
    if ok.any():
        e_tob = tob[ok] - ref_tob[ok]
        out["tob_rmse"] = float(np.sqrt(np.mean(e_tob**2)))
        out["tob_coverage_2sigma"] = float(np.mean(np.abs(e_tob) <= 2.0 * tob_std[ok]))
    return out


def baselines(
    log: CheckedLog, ref: Reference, t_ns: np.ndarray, srpm: float
) -> dict[str, dict[str, float | int]]:
    """The naive estimates of the bit speed at ``t_ns`` (the samples scored), against the
    same reference: the measured top speed (``top_speed``, interpolated) and a constant,
    ``srpm`` (``mean_top_speed``: the mean set point past the start-up, else the mean
    measured top speed, ``_srpm``)."""
    truth_at = _at(t_ns, ref.t_ns, ref.bit_rpm)
    out = {"mean_top_speed": _rmse(srpm - truth_at, srpm)}
    surface = [e.msg for e in log.of_topic(SURFACE.name) if e.msg.get(TOP_SPEED.field) is not None]
    if surface:
        t = np.array([m.t_ns for m in surface], dtype=np.int64)
        top = np.array([m[TOP_SPEED.field] for m in surface], dtype=float)
        out["top_speed"] = _rmse(_at(t_ns, t, top) - truth_at, srpm)
    return out


def scored_reference(
    log: CheckedLog, config: FilterConfig, t0_ns: int, skip_s: float = SCORE_SKIP_S
) -> Reference:
    """``reference``, refused when it ends within the first ``skip_s``: such a score would
    be made on no sample at all."""
    ref = reference(log, config, t0_ns)
    span_s = (int(ref.t_ns[-1]) - int(ref.t_ns[0])) / 1e9
    if span_s <= skip_s:
        raise EstimationError(
            f"{log.path}: nothing to score: its {ref.name} reference spans {span_s:.1f} s and "
            f"every score leaves out the first {skip_s:g} s (the filter settling): score a "
            "longer log, or leave out less with --score-skip S"
        )
    return ref


def score(
    run: Run, log: Log | CheckedLog, config: FilterConfig, skip_s: float = SCORE_SKIP_S
) -> dict[str, Any]:
    """RMSE and 2-sigma coverage against the ``reference`` (named in the result), overall
    and per mode, for the filter (``realtime``) and the smoother (``smoothed``), and the
    naive ``baselines`` on the filter's samples; the first ``skip_s`` are left out, and so
    are the samples where the reference has no data (counted, ``*_without_reference``);
    ``damage`` is what the file lost (``replay.checked``, ``{}`` for a clean file)."""
    checked = _checked(log)
    ref = scored_reference(checked, config, run.t0_ns, skip_s)
    srpm = _srpm(checked)
    start = ref.t_ns[0] + int(skip_s * 1e9)
    result: dict[str, Any] = {
        "reference": ref.name,
        "srpm": srpm,
        "skip_s": skip_s,
        "stick_slip_resolved": run.resolved,
        "smoother_lag_s": run.smoother_lag_s,
        "reinitializations": int(run.counters.get("reinit", 0)),
        "smoother_resets": int(run.counters.get("smoother_resets", 0)),
        "damage": checked.damage(),
        **run.gap_report(),
    }
    for label, items in (("realtime", run.estimates), ("smoothed", run.smoothed)):
        rows = [e for e in items if e.t_ns >= start]
        covered = ref.covers(np.array([e.t_ns for e in rows], dtype=np.int64))
        result[f"{label}_without_reference"] = int(covered.size - covered.sum())
        rows = [e for e, ok in zip(rows, covered, strict=True) if ok]
        t = np.array([e.t_ns for e in rows], dtype=np.int64)
        cols = [np.array([getattr(e, f) for e in rows], dtype=float) for f in _FIELDS]
        modes = np.array([e.mode for e in rows])
        block: dict[str, Any] = {"all": _metrics(t, *cols, ref, srpm)}
        for mode in sorted(set(modes.tolist())):
            k = modes == mode
            block[mode] = _metrics(t[k], *(c[k] for c in cols), ref, srpm)
        result[label] = block
        if label == "realtime":
            result["baselines"] = baselines(checked, ref, t, srpm)
    return result


_FIELDS = ("bit_rpm", "bit_rpm_std", "tob_nm", "tob_nm_std")


# The surface-only run that the downhole clock is measured against covers at most this
# much of the log: dozens of stick-slip cycles of a field string.
CLOCK_SPAN_S = 300.0
GIVEN, SCENARIO, ONE_ACQUISITION, MEASURED_CLOCK, UNMEASURABLE = (
    "given",
    "scenario record",
    "import record: one time axis for every stream",
    "measured from the log",
    "not measurable (the bit speed has no features to align on, or the surface-only "
    "estimate does not follow them): taken as 0 s; give --downhole-clock-offset S",
)


@dataclass(frozen=True)
class DownholeClock:
    """The downhole clock the run maps the tool's stamps with, and where it came from."""

    offset_s: float
    drift_ppm: float
    source: str
    fit: ClockFit | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "offset_s": self.offset_s,
            "drift_ppm": self.drift_ppm,
            "source": self.source,
        }
        if self.fit is not None:
            out["fit"] = self.fit.to_dict()
        return out

    def describe(self) -> str:
        return f"downhole clock: {self.offset_s:+.3f} s against the surface clock, {self.source}"


def _downhole_bit_speeds(log: CheckedLog) -> list[Message]:
    return [e.msg for e in log.of_topic(DOWNHOLE.name) if e.msg.get(BIT_SPEED.field) is not None]


def measure_downhole_clock(
    log: CheckedLog, model: Model, config: FilterConfig, chain: LumpedChain
) -> DownholeClock:
    """The tool's clock offset, fitted against a surface-only run over the first
    ``CLOCK_SPAN_S`` (``twin.estimate.clock``). That run takes the WOB the filter would
    see, else the tool's median WOB (the alignment needs the cycle's timing, not its
    torque level)."""
    downhole = _downhole_bit_speeds(log)
    wob = config.wob_default_n
    if wob is None:
        wobs = [m[DOWNHOLE_WOB.field] for m in downhole if m.get(DOWNHOLE_WOB.field) is not None]
        wob = float(np.median(wobs)) if wobs else None
    surface_only = replace(config, use_downhole=False, wob_default_n=wob)
    run = run_log(log, model, surface_only, chain, span_s=CLOCK_SPAN_S)
    ref = run.smoothed or run.estimates
    ref_t = np.array([(e.t_ns - run.t0_ns) * 1e-9 for e in ref])
    ref_rpm = np.array([e.bit_rpm for e in ref])
    own_s = np.array([m.t_ns - run.t0_ns for m in downhole], dtype=np.int64) * 1e-9
    # the tool's stamps with the drift taken out, the offset left to the fit
    tool_t = from_clock(own_s, 0.0, config.downhole_clock_drift_ppm)
    f1 = natural_frequencies(chain, "top_fixed", 1).frequencies_hz[0]
    fit = fit_offset(
        ref_t,
        ref_rpm,
        tool_t,
        np.array([m[BIT_SPEED.field] for m in downhole], dtype=float),
        search_half_range_s(f1),
        config.dt_s,
    )
    if not fit.resolved:
        return DownholeClock(0.0, config.downhole_clock_drift_ppm, UNMEASURABLE, fit)
    return DownholeClock(fit.offset_s, config.downhole_clock_drift_ppm, MEASURED_CLOCK, fit)


def downhole_clock(
    log: CheckedLog,
    model: Model,
    config: FilterConfig,
    chain: LumpedChain,
    given_s: float | None,
    needed: bool,
) -> DownholeClock | None:
    """The clock of the run: ``given_s``, else the scenario record's, else the surface
    clock where the import record says one time axis carries every stream, else measured
    when the run ``needed`` it (it fuses or scores against the downhole stream) and the log
    has one; None when the run has no use for it."""
    drift = config.downhole_clock_drift_ppm
    if given_s is not None:
        return DownholeClock(given_s, drift, GIVEN)
    if not (needed and _downhole_bit_speeds(log)):
        return None
    if documented_sensors(log.log) is not None:
        return DownholeClock(config.downhole_clock_offset_s, drift, SCENARIO)
    if log.log.metadata.get(META_IMPORT, {}).get(IMPORT_CLOCK) == ONE_TIME_AXIS:
        return DownholeClock(0.0, 0.0, ONE_ACQUISITION)
    return measure_downhole_clock(log, model, config, chain)


def with_clock(config: FilterConfig, clock: DownholeClock) -> FilterConfig:
    """``config`` on ``clock``. A log orders the tool's samples by their own stamps, so a
    tool clock ahead by ``d`` puts each sample ``d`` later in the log than its surface time:
    the reorder window holds the surface samples that much longer for it."""
    return replace(
        config,
        downhole_clock_offset_s=clock.offset_s,
        downhole_clock_drift_ppm=clock.drift_ppm,
        reorder_window_s=config.reorder_window_s + max(clock.offset_s, 0.0),
    )


def estimate_file(
    path: str | Path,
    model: Model,
    *,
    chain: LumpedChain | None = None,
    config: FilterConfig | None = None,
    out: str | Path | None = None,
    with_score: bool = False,
    score_skip_s: float = SCORE_SKIP_S,
    downhole_clock_offset_s: float | None = None,
    say: Callable[[str], None] = print,
) -> tuple[Run, dict[str, Any] | None]:
    """``twin estimate``: what the file lost goes to ``say`` first (``replay.checked``), then
    the downhole clock when the run fuses or scores against the downhole stream
    (``downhole_clock``: given, documented or measured)."""
    checked = open_checked(path)
    for line in checked.report_lines():
        say(line)
    # the filter starts on a surface sample: a downhole stream alone gives nothing
    surface = checked.require(SURFACE.name, purpose="to estimate on")
    cfg = config_for_log(checked, config or FilterConfig())
    if with_score:
        # a score that cannot be made fails before the filter runs
        scored_reference(checked, cfg, surface[0].msg.t_ns, score_skip_s)
    chain = chain or chain_of_log(checked.log)
    needed = cfg.use_downhole or (with_score and not checked.of_topic(TRUTH.name))
    clock = downhole_clock(checked, model, cfg, chain, downhole_clock_offset_s, needed)
    if clock is not None:
        say(f"{path}: {clock.describe()}")
        cfg = with_clock(cfg, clock)
    run = run_log(checked, model, cfg, chain, out)
    if not with_score:
        return run, None
    scores = score(run, checked, cfg, score_skip_s)
    if clock is not None:
        scores["downhole_clock"] = clock.to_dict()
    return run, scores


def no_estimate_reason(counters: Mapping[str, int], config: FilterConfig) -> str:
    """Why a run produced nothing, from its estimator's counters."""
    missing = counters.get("no_wob", 0)
    if missing:
        streams = "surface and downhole streams" if config.use_downhole else "surface stream"
        withheld = "" if config.use_downhole else " (it is not taken from a withheld stream)"
        return (
            f"no weight on bit in the {streams} ({missing} samples waited for one): give it "
            f"with --wob N{withheld}"
        )
    counts = ", ".join(f"{k} {v}" for k, v in sorted(counters.items()) if v) or "none"
    return f"the filter never started (counters: {counts})"
