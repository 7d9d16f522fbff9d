"""What the filter hands out: bit estimates at surface samples, the grid steps the
smoother needs, and events; and how sure an estimate of the bit speed can be."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from twin.gaps import Gap

FUSED = "fused"
SURFACE_ONLY = "surface-only"

# A stick-slip cycle lasts about four torsional travel times; resolving its stick and slip
# phases from surface data needs about ten samples per cycle.
RESOLVE_FRACTION_OF_TRAVEL = 0.4


class Innovation(NamedTuple):
    nis: float
    dof: int
    nis_mean: float
    window_n: int


@dataclass(frozen=True)
class BitEstimate:
    """The filter's estimate at a surface sample."""

    t_ns: int
    bit_rpm: float
    bit_rpm_std: float
    tob_nm: float
    tob_nm_std: float
    mode: str
    innovation: Innovation
    sensors: Mapping[str, Innovation]
    resolved: bool
    reinitialized: bool


class GridStep(NamedTuple):
    """One grid step as the smoother needs it: prior, Jacobian into it, final posterior,
    and the surface samples (their stamps) applied there."""

    k: int
    x_prior: np.ndarray
    p_prior: np.ndarray
    f: np.ndarray  # from step k-1 into step k
    x_post: np.ndarray
    p_post: np.ndarray
    tob_nm: float
    tob_grad: np.ndarray
    mode: str
    surface_t_ns: tuple[int, ...]
    # the bit speed's spread between samples when the surface rate cannot resolve
    # stick-slip, for the smoothed estimate's variance (``bit_variance``)
    bit_var_unresolved: float = 0.0


@dataclass(frozen=True)
class Outputs:
    estimates: tuple[BitEstimate, ...] = ()
    records: tuple[GridStep, ...] = ()
    events: tuple[str, ...] = ()  # "stale_downhole", "reinit: ...", ...
    gaps: tuple[Gap, ...] = ()  # restarts after a pause in the data (``twin.gaps``)


def bit_variance(p_bit: float, spread: float) -> float:
    """Variance of a bit-speed estimate: the filter's (or smoother's) ``p_bit``, or, when
    the surface samples are too sparse to place the bit in its stick-slip cycle, the
    spread of the predicted bit speed between samples if that is larger. With the phase
    lost, the error about the prediction is as large as the cycle's own spread; the
    covariance already holds the part of that spread the filter accounts for, so the two
    are not added (on 1 Hz field logs, seeds 1-8, their sum gave a mean z^2 of 0.45-0.73,
    the larger of the two 0.65-1.02)."""
    return max(p_bit, spread, 0.0)
