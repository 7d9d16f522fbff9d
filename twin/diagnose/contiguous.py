"""The part of a log a diagnosis simulates: never through a gap (``twin.gaps``).

The model runs free from rest over the data span, so a pause of hours would be simulated
step by step and compared with nothing. A log with gaps longer than the string's gap bound
is diagnosed on its longest contiguous part, its times moved to start at 0 when it is not
the first part; the note says which part, and each gap is said on stderr.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from twin.analysis.modes import natural_frequencies
from twin.diagnose.data import Measured, Series
from twin.gaps import string_gap_bound_s
from twin.rig import LumpedChain


def gap_bound_of(chain: LumpedChain) -> float:
    return string_gap_bound_s(natural_frequencies(chain, "top_fixed", 1).frequencies_hz[0])


def longest_part(meas: Measured, bound_s: float) -> Measured:
    """``meas`` restricted to its longest stretch without a gap longer than ``bound_s``."""
    t = np.unique(np.concatenate([s.t_s for s in meas.channels.values()]))
    cuts = np.flatnonzero(np.diff(t) > bound_s)
    if not cuts.size:
        return meas
    starts = np.concatenate(([0], cuts + 1))
    ends = np.concatenate((cuts, [t.size - 1]))
    for a, b in zip(t[cuts], t[cuts + 1], strict=True):
        print(
            f"twin: {meas.source}: gap: no data from t = {a:.3f} s to {b:.3f} s "
            f"({b - a:.1f} s): not simulated",
            file=sys.stderr,
        )
    i = int(np.argmax(t[ends] - t[starts]))
    t0, t1 = float(t[starts[i]]), float(t[ends[i]])
    shift = t0 if i > 0 else 0.0

    def part(s: Series | None) -> Series | None:
        if s is None:
            return None
        w = s.within(t0, t1)
        return Series(w.t_s - shift, w.y)

    channels = {k: v for k, v in ((k, part(s)) for k, s in meas.channels.items()) if v}
    note = (
        f"{cuts.size} gap(s) longer than {bound_s:.1f} s: diagnosed the longest contiguous "
        f"part, t = {t0:.3f} to {t1:.3f} s of the log"
        + (f" (its times start at 0 here, {shift:.3f} s earlier)" if shift else "")
    )
    wob = part(meas.wob_input)
    assert wob is not None
    return replace(
        meas,
        channels={k: v for k, v in channels.items() if v.t_s.size >= 2},
        top_speed=part(meas.top_speed),
        setpoint=part(meas.setpoint),
        motor_torque=part(meas.motor_torque),
        wob_input=wob,
        phi_bit=part(meas.phi_bit),
        notes=(*meas.notes, note),
    )
