"""The downhole tool's clock against the surface clock, measured from a log that does not
document it.

A downhole sub stamps its samples on its own clock; merged into a rig's export, they
come stamped as the tool saw them, some tenths of a second (or more) off the surface
clock. Fused on a wrong clock, every downhole bit speed contradicts the surface data:
on the foreign corpus a 0.2-0.5 s offset took the fused bit-speed error from about 1 % of
SRPM to over 30 %.

The offset is the shift that best lays the tool's bit speed onto the surface-only
estimate of the same bit speed (a filter run that does not see the downhole stream): the
least mean square difference over shifts within half a stick-slip period each way (a
cycle repeats after a period, so a larger shift would be ambiguous), refined by a parabola
through the best grid point and its neighbours. It is measurable only when the bit speed
has features and the estimate follows them: the best shift must fit clearly
better than a typical one (``MIN_CONTRAST``; a bit turning steadily has nothing to align
on, and then its clock matters little), and the estimate must explain most of the tool's
swings (``MAX_MISFIT``; a surface-only estimate that misses the cycle would lay the tool's
samples anywhere). Drift (tens of ppm, a few ms over minutes) is not fitted.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from twin.estimate import EstimationError
from twin.gaps import stick_slip_period_s

# The best shift's RMS difference must be below this fraction of the median over the
# searched shifts: in stick-slip it is a few per cent of it, for a steady bit near 1.
MIN_CONTRAST = 0.5
# ... and below this fraction of the tool's own spread (three quarters of its variance
# explained)
MAX_MISFIT = 0.5
MIN_SAMPLES = 10


@dataclass(frozen=True)
class ClockFit:
    """A measured downhole clock offset (s, tool clock minus surface clock) and how well
    it is determined: the RMS difference (rpm) at the best shift, ``contrast`` that over
    the median of the searched shifts, ``tool_std_rpm`` the spread of the tool's samples,
    ``resolved`` whether the fit passes both tests of the module doc."""

    offset_s: float
    rmse_rpm: float
    contrast: float
    tool_std_rpm: float
    half_range_s: float
    n: int

    @property
    def resolved(self) -> bool:
        return self.contrast < MIN_CONTRAST and self.rmse_rpm <= MAX_MISFIT * self.tool_std_rpm

    def to_dict(self) -> dict[str, float | int | bool]:
        return {**asdict(self), "resolved": self.resolved}


def search_half_range_s(first_mode_hz: float) -> float:
    """Half a stick-slip period of a string whose first top-fixed mode is ``first_mode_hz``
    (``twin.gaps.stick_slip_period_s``)."""
    if not first_mode_hz > 0:
        raise EstimationError(f"first mode must be > 0 Hz, got {first_mode_hz!r}")
    return 0.5 * stick_slip_period_s(first_mode_hz)


def fit_offset(
    ref_t_s: np.ndarray,
    ref_rpm: np.ndarray,
    tool_t_s: np.ndarray,
    tool_rpm: np.ndarray,
    half_range_s: float,
    step_s: float,
) -> ClockFit:
    """The offset ``d`` (s) for which the tool's samples, taken at surface time
    ``tool_t_s - d``, best match the reference bit speed ``ref_rpm`` at ``ref_t_s``
    (surface clock, increasing); shifts from ``-half_range_s`` to ``+half_range_s`` in
    ``step_s``."""
    if not (half_range_s > 0 and step_s > 0):
        raise EstimationError(
            f"clock search needs a range and a step > 0, got {half_range_s}, {step_s}"
        )
    shifts = np.arange(-half_range_s, half_range_s + 0.5 * step_s, step_s)
    lo, hi = ref_t_s[0] + half_range_s, ref_t_s[-1] - half_range_s
    inside = (tool_t_s >= lo) & (tool_t_s <= hi)  # every shift sees the same samples
    t, v = tool_t_s[inside], tool_rpm[inside]
    if t.size < MIN_SAMPLES:
        raise EstimationError(
            f"too few downhole samples ({t.size}) overlap the surface-only estimate to "
            "measure the downhole clock"
        )
    rms = np.array(
        [np.sqrt(np.mean((np.interp(t - d, ref_t_s, ref_rpm) - v) ** 2)) for d in shifts]
    )
    i = int(np.argmin(rms))
    offset = float(shifts[i])
    if 0 < i < shifts.size - 1:
        a, b, c = rms[i - 1] ** 2, rms[i] ** 2, rms[i + 1] ** 2
        curvature = a - 2 * b + c
        if curvature > 0:
            offset += 0.5 * step_s * (a - c) / curvature
    median = float(np.median(rms))
    contrast = float(rms[i] / median) if median > 0 else 1.0
    return ClockFit(
        float(offset), float(rms[i]), contrast, float(np.std(v)), float(half_range_s), int(t.size)
    )
