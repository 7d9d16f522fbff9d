"""Sensors as a rig has them: each stream samples on its own clock (offset and drift against
the true time), at its own rate, by point samples or by averages over the sample interval
(EDR-like); each channel adds Gaussian noise at the sample rate, encoder quantization,
spikes and dropouts. Every imperfection can be switched off (its value 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from twin.errors import WaveSimError

SPIKES = ("pair", "single")


@dataclass(frozen=True)
class Channel:
    """One measured quantity, SI.

    ``spike="pair"`` moves ``spike_size`` from one sample to the next: a dip and an equal
    rebound, so the integrated angle is kept (the UFRJ lab log's top-speed glitches are dips
    followed by rebounds); ``"single"`` is an outlier on one sample. ``dropout`` is the fraction
    of samples lost (empty cells)."""

    noise_std: float = 0.0
    quantum: float = 0.0
    spike_rate_hz: float = 0.0
    spike_size: float = 0.0
    spike: str = "pair"
    dropout: float = 0.0

    def __post_init__(self) -> None:
        if self.spike not in SPIKES:
            raise WaveSimError(f"spike must be one of {', '.join(SPIKES)}, got {self.spike!r}")
        for name in ("noise_std", "quantum", "spike_rate_hz", "spike_size"):
            if not getattr(self, name) >= 0:
                raise WaveSimError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0 <= self.dropout < 1:
            raise WaveSimError(f"dropout must lie in [0, 1), got {self.dropout!r}")

    def apply(self, x: np.ndarray, rate_hz: float, rng: np.random.Generator) -> np.ndarray:
        y = x + rng.normal(0.0, self.noise_std, x.size) if self.noise_std else x.copy()
        if self.spike_rate_hz and self.spike_size:
            n = rng.poisson(self.spike_rate_hz * x.size / rate_hz)
            at = rng.choice(max(1, x.size - 1), size=min(n, max(1, x.size - 1)), replace=False)
            size = self.spike_size * rng.choice([-1.0, 1.0], at.size)
            y[at] += size
            if self.spike == "pair":
                y[at + 1] -= size
        if self.quantum:
            y = np.round(y / self.quantum) * self.quantum
        if self.dropout:
            y[rng.random(y.size) < self.dropout] = np.nan
        return y


@dataclass(frozen=True)
class Stream:
    """A stream's clock and sampling: the stamp of sample k is k / rate_hz on the sensor's
    clock, which reads t_true (1 + drift_ppm 1e-6) + offset_s."""

    rate_hz: float
    offset_s: float = 0.0
    drift_ppm: float = 0.0
    average: bool = False

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise WaveSimError(f"rate must be > 0 Hz, got {self.rate_hz!r}")

    def true_time_s(self, stamp_s: np.ndarray) -> np.ndarray:
        return (stamp_s - self.offset_s) / (1.0 + self.drift_ppm * 1e-6)

    def sample(
        self, t_s: np.ndarray, values: dict[str, np.ndarray]
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Stamps (sensor clock, s) and the values seen at them, within the run."""
        lo = np.ceil((t_s[0] * (1 + self.drift_ppm * 1e-6) + self.offset_s) * self.rate_hz)
        hi = np.floor((t_s[-1] * (1 + self.drift_ppm * 1e-6) + self.offset_s) * self.rate_hz)
        stamps = np.arange(lo, hi + 1) / self.rate_hz
        at = self.true_time_s(stamps)
        if self.average:
            # the mean over the interval ending at each sample, from the running integral
            dt = np.diff(t_s, prepend=t_s[0])
            out = {}
            for name, x in values.items():
                integral = np.cumsum(x * dt)
                start = np.maximum(at - 1.0 / self.rate_hz, t_s[0])
                span = np.maximum(at - start, 1e-12)
                out[name] = (np.interp(at, t_s, integral) - np.interp(start, t_s, integral)) / span
            keep = at - 1.0 / self.rate_hz >= t_s[0]
            return stamps[keep], {k: v[keep] for k, v in out.items()}
        return stamps, {name: np.interp(at, t_s, x) for name, x in values.items()}


def first_order_lag(t_s: np.ndarray, x: np.ndarray, tau_s: float) -> np.ndarray:
    """x seen through a first-order lag tau_s (exact for x held over each step), as a hook
    load sees the WOB through the string's axial compliance and the line."""
    if tau_s <= 0:
        return x.copy()
    dt = float(t_s[1] - t_s[0])
    a = np.exp(-dt / tau_s)
    y, _ = lfilter([1.0 - a], [1.0, -a], x, zi=[a * x[0]])
    return y
