"""Torsional natural frequencies of the lumped chain (undamped, M q'' + K q = 0)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin.errors import TwinError
from twin.rig import LumpedChain, free_modes

BOUNDARIES = ("free", "top_fixed")


@dataclass(frozen=True)
class Modes:
    frequencies_hz: tuple[float, ...]
    boundary: str
    elements: int

    def to_dict(self) -> dict[str, object]:
        return {
            "frequencies_hz": list(self.frequencies_hz),
            "boundary": self.boundary,
            "elements": self.elements,
        }


def natural_frequencies(chain: LumpedChain, boundary: str = "free", count: int = 6) -> Modes:
    """Lowest ``count`` natural frequencies (Hz).

    ``free``: both ends free; the first value is the rigid-body mode (0 Hz), as in
    seed 000_51bd42a042b0634d Sect. 3 ([0.00, 0.17, ...] Hz). ``top_fixed``: the top node is
    held (an ideal speed source), whose first mode is the stick-slip frequency.
    """
    if boundary not in BOUNDARIES:
        raise TwinError(f"boundary must be one of {', '.join(BOUNDARIES)}, got {boundary!r}")
    if count < 1:
        raise TwinError(f"count must be >= 1, got {count}")
    j = np.asarray(chain.inertia_kg_m2)
    k = chain.stiffness_matrix()
    if boundary == "top_fixed":
        j, k = j[1:], k[1:, 1:]
    omega, _ = free_modes(j, k)
    freqs = omega[:count] / (2.0 * math.pi)
    if boundary == "free":
        freqs[0] = 0.0  # rigid-body mode: the eigen-solver returns round-off
    return Modes(tuple(float(f) for f in freqs), boundary, chain.n_elements)
