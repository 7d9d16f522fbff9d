"""The stick-slip index: how far the bit speed swings over a window, against a reference."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from twin.errors import TwinError

# The reference speed: the surface set point SRPM (the seed's) or the window's mean bit
# speed (industry simulators').
CONVENTIONS = ("srpm", "mean")


def stick_slip_index_pct(speed: ArrayLike, reference: float) -> float:
    """SS(%) = (max - min) / (2 reference) * 100 over a window of bit speeds
    (seed 000_51bd42a042b0634d Eq. 6, reference SRPM); speeds and reference in one unit."""
    x = np.asarray(speed, dtype=float)
    if x.size == 0:
        raise TwinError("stick-slip index of an empty window")
    if not reference > 0:
        raise TwinError(f"stick-slip index needs a positive reference speed, got {reference}")
    return float((x.max() - x.min()) / (2.0 * reference) * 100.0)
