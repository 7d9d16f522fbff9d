"""Sensor models of the log generator: what a data acquisition makes of the true signals.

Per stream: sample instants (regular, or irregular like a software DAQ, plus Gaussian
jitter), anti-alias averaging of each analog channel over the sample period before
sampling, white noise, encoder quantization for speeds derived from encoder counts,
telemetry dropouts (Poisson outages of exponential length) and the stream's clock (offset
and drift against the true time). True channels are SI and named with their unit
(``omega_bit_rad_s``, ``tob_nm``, ``phi_top_rad``); message fields get the unit of their
own names (``rpm``, ``torque_nm``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from replay.channels import Signal, to_clock
from replay.quantities import convert, unit_of
from twin.errors import GeneratorError

SIGNIFICANT_DIGITS = 7  # reporting resolution of every measured value


@dataclass(frozen=True)
class Channel:
    """One sensor: the signal it measures (``replay.channels``), its noise and (for speeds)
    encoder; it sees the signal's own true channel unless ``sees`` names another of the
    signal's sources (a torque sub at the bit sees the TOB)."""

    signal: Signal
    noise_std: float = 0.0  # in the unit of the message field
    encoder_ticks: int | None = None  # counts per revolution: speed from counts
    sees: str | None = None

    def __post_init__(self) -> None:
        s = self.signal
        if self.encoder_ticks is not None and s.angle is None:
            raise GeneratorError(f"encoder channel {s.wire}: {s.sim_output} is not a speed")
        if self.sees is not None and self.sees not in s.sources:
            raise GeneratorError(
                f"channel {s.wire} cannot see {self.sees!r} (its sources: {', '.join(s.sources)})"
            )

    @property
    def field(self) -> str:
        """Message field, e.g. ``rpm``."""
        return self.signal.field

    @property
    def source(self) -> str:
        """True channel: a quantity, or the angle an encoder counts."""
        if self.encoder_ticks is not None:
            return self.signal.angle or ""
        return self.sees or self.signal.sim_output


@dataclass(frozen=True)
class StreamSpec:
    """How one stream (surface or downhole) is acquired."""

    topic: str
    rate_hz: float
    channels: tuple[Channel, ...]
    nulls: tuple[Signal, ...] = ()  # required fields the source does not measure
    jitter_s: float = 0.0  # std of the sample instant around its nominal time
    interval_spread: float = 0.0  # irregular DAQ: periods uniform in (1 +- spread) / rate
    dropout_per_s: float = 0.0  # rate of telemetry outages
    dropout_mean_s: float = 0.0  # mean outage length
    clock_offset_s: float = 0.0  # stream clock minus true time at t = 0
    clock_drift_ppm: float = 0.0

    def __post_init__(self) -> None:
        if not (self.rate_hz > 0 and math.isfinite(self.rate_hz)):
            raise GeneratorError(f"{self.topic}: sample rate must be > 0 Hz, got {self.rate_hz!r}")
        if not 0 <= self.interval_spread < 0.5:
            raise GeneratorError(f"{self.topic}: interval spread must be in [0, 0.5)")
        for s in (*(c.signal for c in self.channels), *self.nulls):
            if s.topic != self.topic:
                raise GeneratorError(f"{self.topic} stream: {s.wire} is another stream's")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


def sample_times(spec: StreamSpec, duration_s: float, rng: np.random.Generator) -> np.ndarray:
    """True instants of the samples in [period, duration], strictly increasing."""
    period = spec.period_s
    n = int(duration_s * spec.rate_hz * (1.0 + spec.interval_spread)) + 2
    if spec.interval_spread > 0:
        steps = period * (1.0 + spec.interval_spread * rng.uniform(-1.0, 1.0, n))
        t = np.cumsum(steps)
    else:
        t = period * np.arange(1, n + 1)
    if spec.jitter_s > 0:
        t = t + np.clip(rng.normal(0.0, spec.jitter_s, n), -0.4 * period, 0.4 * period)
    return t[(t >= period) & (t <= duration_s)]


def kept_after_dropouts(
    t: np.ndarray, spec: StreamSpec, duration_s: float, rng: np.random.Generator
) -> np.ndarray:
    """Mask of the samples that survive the telemetry outages."""
    keep = np.ones(t.shape, dtype=bool)
    if spec.dropout_per_s <= 0 or spec.dropout_mean_s <= 0:
        return keep
    n = rng.poisson(spec.dropout_per_s * duration_s)
    starts = rng.uniform(0.0, duration_s, n)
    lengths = rng.exponential(spec.dropout_mean_s, n)
    for s, length in zip(starts, lengths, strict=True):
        keep &= ~((t >= s) & (t < s + length))
    return keep


def box_average(t_fine: np.ndarray, x: np.ndarray, t: np.ndarray, window_s: float) -> np.ndarray:
    """Mean of the piecewise-linear signal (t_fine, x) over [t - window_s, t] (anti-alias)."""
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t_fine))])
    lo = np.clip(t - window_s, t_fine[0], t_fine[-1])
    hi = np.clip(t, t_fine[0], t_fine[-1])
    span = hi - lo
    area = np.interp(hi, t_fine, cum) - np.interp(lo, t_fine, cum)
    return np.where(span > 0, area / np.where(span > 0, span, 1.0), np.interp(hi, t_fine, x))


def encoder_speed(
    t_fine: np.ndarray, phi_rad: np.ndarray, t: np.ndarray, ticks: int, first_period_s: float
) -> np.ndarray:
    """Speed (rad/s) from encoder counts differenced between consecutive samples."""
    tick = 2.0 * math.pi / ticks
    counts = np.floor(np.interp(t, t_fine, phi_rad) / tick)
    before = np.floor(np.interp(t[:1] - first_period_s, t_fine, phi_rad) / tick)
    dt = np.diff(np.concatenate([t[:1] - first_period_s, t]))
    return np.diff(np.concatenate([before, counts])) * tick / dt


def measure(
    spec: StreamSpec,
    t_fine: np.ndarray,
    truth: dict[str, np.ndarray],
    t: np.ndarray,
    rng: np.random.Generator,
) -> dict[str, np.ndarray]:
    """Measured values of every channel of ``spec`` at the instants ``t``, in field units."""
    out: dict[str, np.ndarray] = {}
    for ch in spec.channels:
        if ch.source not in truth:
            raise GeneratorError(f"{spec.topic}.{ch.field}: no true channel {ch.source!r}")
        x = truth[ch.source]
        if ch.encoder_ticks is not None:
            si = encoder_speed(t_fine, x, t, ch.encoder_ticks, spec.period_s)
            si_unit = "rad / s"
        else:
            si = box_average(t_fine, x, t, spec.period_s)
            si_unit = unit_of(ch.source) or ""
        target = unit_of(ch.field) or si_unit
        value = convert(si, si_unit, target, f"{spec.topic}.{ch.field}") if si_unit else si
        if ch.noise_std > 0:
            value = value + rng.normal(0.0, ch.noise_std, value.shape)
        out[ch.field] = value
    return out


def stamps_ns(spec: StreamSpec, t: np.ndarray, t0_ns: int) -> np.ndarray:
    """Time stamps of the samples on the stream's own clock (integer ns)."""
    local = to_clock(t, spec.clock_offset_s, spec.clock_drift_ppm)
    return t0_ns + np.round(local * 1e9).astype(np.int64)


def reported(values: np.ndarray) -> list[float]:
    """Values as a sensor reports them: a fixed number of significant digits."""
    return [float(f"{v:.{SIGNIFICANT_DIGITS}g}") for v in values.tolist()]
