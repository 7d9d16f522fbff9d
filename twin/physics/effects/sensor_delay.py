"""What a downhole sub reports: its averaging window and its clock offset."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from twin.errors import SimulationError
from twin.physics.base import EFFECTS, EffectBase, Range, Ranges


@EFFECTS.register("sensor_delay")
@dataclass(frozen=True, slots=True)
class SensorDelay(EffectBase):
    """y(t) = (1 / window_s) * integral of x over [t - delay_s - window_s, t - delay_s]

    applied to every downhole channel: a trailing moving average over window_s followed by
    a delay of delay_s (y(t) = x(t - delay_s) when window_s = 0). Seed
    000_51bd42a042b0634d Sect. 2: the downhole sub samples at 10 kHz and downsamples and
    filters before recording at 50 Hz, hence the default 20 ms window; delay_s is the
    offset between the sub's clock and the surface log. Before the first sample the
    window holds the first value; the channels are linear interpolants of their samples.
    """

    delay_s: float = 0.0
    window_s: float = 0.02

    RANGES: ClassVar[Ranges] = {
        # a clock offset beyond a minute means the logs are not aligned at all; the
        # diagnosis searches the first 5 s
        "delay_s": Range(0.0, 60.0, "clock offset, s (seed 000 Sect. 2)", fit=(0.0, 5.0)),
        # seed 000: 20 ms; a window beyond 10 s averages stick-slip away
        "window_s": Range(0.0, 10.0, "averaging window, s (seed 000 Sect. 2: 0.02)"),
    }

    INVALID = ({"delay_s": -0.1}, {"window_s": -0.01})

    def sensor_transform(
        self, t_s: np.ndarray, channels: dict[str, np.ndarray]
    ) -> dict[str, np.ndarray]:
        t = np.asarray(t_s, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
            raise SimulationError(
                f"{self.name}: time stamps must be a 1-D, strictly increasing array"
            )
        return {key: self._sense(t, key, np.asarray(x, dtype=float)) for key, x in channels.items()}

    def _sense(self, t: np.ndarray, key: str, x: np.ndarray) -> np.ndarray:
        if x.shape != t.shape:
            raise SimulationError(
                f"{self.name}: channel {key} has shape {x.shape}, time stamps {t.shape}"
            )
        hi = np.clip(t - self.delay_s, t[0], t[-1])
        if self.window_s == 0.0:
            return np.interp(hi, t, x)
        # exact integral of the piecewise-linear channel: trapezoids, then a partial segment
        lo_t = t - self.delay_s - self.window_s
        before = np.clip(t[0] - lo_t, 0.0, None)  # part of the window before the first sample
        lo = np.clip(lo_t, t[0], t[-1])
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t))])
        area = _integral(t, x, cum, hi) - _integral(t, x, cum, lo) + x[0] * before
        span = hi - lo + before
        return np.where(span > 0.0, area / np.where(span > 0.0, span, 1.0), np.interp(hi, t, x))


def _integral(t: np.ndarray, x: np.ndarray, cum: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Integral of the linear interpolant of (t, x) from t[0] to ``at`` (within [t0, t_end])."""
    i = np.clip(np.searchsorted(t, at, side="right") - 1, 0, t.size - 2)
    dt = at - t[i]
    slope = (x[i + 1] - x[i]) / (t[i + 1] - t[i])
    return cum[i] + x[i] * dt + 0.5 * slope * dt * dt
