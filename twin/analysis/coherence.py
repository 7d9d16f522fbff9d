"""How much of the bit's stick-slip a surface speed carries: the coherence between the top
and the bit speed at the stick-slip frequency, and the transfer between them there.

A surface-only estimate can place the bit in its cycle only as far as the surface signal
holds the cycle's phase. The magnitude-squared coherence ``C(f) = |P_tb|^2 / (P_tt P_bb)``
(Welch estimates) is the fraction of the bit speed's power at ``f`` that a linear filter of
the top speed accounts for: near 1 the surface signal carries the phase, near 0 it does
not. The transfer ``H(f) = P_tb / P_tt`` gives the bit's swing per unit of the top's and its
phase: a bit that *leads* the top speed drives it (the top is not a stiff speed source but
is swung by the string), which a model that imposes the measured top speed gets backwards.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import signal

from twin.errors import TwinError

# Welch segments long enough for this many stick-slip periods, so the peak is resolved.
PERIODS_PER_SEGMENT = 8.0


@dataclass(frozen=True)
class PhaseCarried:
    """The bit speed's dominant frequency in the band (Hz) and, at it and its first
    harmonic, the coherence with the top speed, the gain |H| (bit swing per top swing) and
    the phase of the bit against the top (degrees, positive: the bit leads)."""

    frequency_hz: float
    coherence: float
    gain: float
    phase_deg: float
    harmonic_coherence: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def phase_carried(
    rate_hz: float, top: ArrayLike, bit: ArrayLike, band_hz: tuple[float, float]
) -> PhaseCarried:
    """``PhaseCarried`` of evenly sampled top and bit speeds (any one unit) at ``rate_hz``,
    the stick-slip frequency sought within ``band_hz``."""
    x = np.asarray(top, dtype=float)
    y = np.asarray(bit, dtype=float)
    lo, hi = band_hz
    if not (x.shape == y.shape and x.ndim == 1):
        raise TwinError("top and bit speed must be one-dimensional and of one length")
    if not (0 < lo < hi < rate_hz / 2):
        raise TwinError(f"band {band_hz} Hz must lie within (0, {rate_hz / 2}) Hz")
    nperseg = int(min(x.size, 2 ** math.ceil(math.log2(PERIODS_PER_SEGMENT * rate_hz / lo))))
    if x.size < 2 * nperseg:
        raise TwinError(
            f"{x.size / rate_hz:.1f} s of data are too short for {PERIODS_PER_SEGMENT:g} "
            f"periods at {lo} Hz in two segments"
        )
    f, p_tt = signal.welch(x, fs=rate_hz, nperseg=nperseg)
    _, p_bb = signal.welch(y, fs=rate_hz, nperseg=nperseg)
    _, p_tb = signal.csd(x, y, fs=rate_hz, nperseg=nperseg)
    coherence = np.abs(p_tb) ** 2 / (p_tt * p_bb)
    inside = np.flatnonzero((f >= lo) & (f <= hi))
    i = int(inside[np.argmax(p_bb[inside])])
    h = p_tb[i] / p_tt[i]
    j = int(np.argmin(np.abs(f - 2 * f[i])))
    return PhaseCarried(
        frequency_hz=float(f[i]),
        coherence=float(coherence[i]),
        gain=float(abs(h)),
        phase_deg=float(np.degrees(np.angle(h))),
        harmonic_coherence=float(coherence[j]),
    )
