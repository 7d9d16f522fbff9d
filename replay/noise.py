"""A sensor's white noise, read off its own record when nothing documents it.

For samples ``x_k = s(t_k) + e_k`` of a smooth signal with white noise of std ``sigma``,
the second difference ``x_{k+1} - 2 x_k + x_{k-1}`` is the noise's ``e_{k+1} - 2 e_k +
e_{k-1}`` (variance ``6 sigma^2``) plus the signal's curvature, which at a rig's sample
rates is small except at a few sharp events (a breakaway, a spike). The median absolute
deviation of the second differences ignores those events: ``sigma = 1.4826 MAD / sqrt(6)``.

A reading quantized to a step ``q`` (an encoder's tick, a converter's resolution) carries
a rounding error of std ``q / sqrt(12)`` on top, which a steady signal shows as no
difference at all; the step is the smallest difference between two readings when every
reading lies on multiples of it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from replay import ReplayError

MAD_TO_STD = 1.4826
MIN_SAMPLES = 20
# readings within this fraction of a step of its multiples lie on its lattice
LATTICE_TOLERANCE = 1e-3


def resolution(values: ArrayLike) -> float:
    """The quantization step of the readings, or 0 when they lie on no lattice."""
    x = np.asarray(values, dtype=float)
    steps = np.abs(np.diff(np.unique(x)))
    steps = steps[steps > 0]
    if steps.size == 0:
        return 0.0
    q = float(steps.min())
    on_lattice = np.abs(x / q - np.round(x / q)) <= LATTICE_TOLERANCE
    return q if bool(np.all(on_lattice)) else 0.0


def white_noise_std(values: ArrayLike, name: str = "channel") -> float:
    """The std of the white noise (and rounding) of evenly sampled ``values`` (module doc)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < MIN_SAMPLES:
        raise ReplayError(
            f"{name}: {x.size} readings are too few to measure the noise (at least {MIN_SAMPLES})"
        )
    d2 = np.diff(x, 2)
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    return math.hypot(MAD_TO_STD * mad / math.sqrt(6.0), resolution(x) / math.sqrt(12.0))
