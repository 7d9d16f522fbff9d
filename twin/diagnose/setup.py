"""A log, rig, model and window ready for diagnosis or calibration."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from twin.diagnose import DiagnosisError
from twin.diagnose.compare import step_for
from twin.diagnose.contiguous import gap_bound_of, longest_part
from twin.diagnose.data import Measured, load_measured
from twin.diagnose.windows import Windows, parse_window
from twin.physics.model import Model, load_model
from twin.rig import LumpedChain, load_rig


@dataclass(frozen=True)
class Case:
    meas: Measured
    chain: LumpedChain
    model: Model
    windows: Windows
    dt_s: float


def load_case(
    log: str,
    model: str,
    rig: str | None,
    window: str | None,
    dt_s: float | None,
    say: Callable[[str], None] = print,
) -> Case:
    """The case of a log; what the file lost is said through ``say`` first."""
    meas = load_measured(log)
    for line in meas.damage_report:
        say(line)
    if rig is not None:
        chain = load_rig(rig)
    elif meas.rig is not None:
        chain = meas.rig
    else:
        raise DiagnosisError(f"{log}: the log has no rig record; give one with --rig RIG.yaml")
    meas = longest_part(meas, gap_bound_of(chain))
    t0, t1 = parse_window(window, *meas.readable_s, meas.sample_interval_s)
    if dt_s is not None and not 0 < dt_s <= 0.1:
        raise DiagnosisError(f"--dt {dt_s!r}: the simulation step must be in (0, 0.1] s")
    return Case(meas, chain, load_model(model), Windows(t0, t1), dt_s or step_for(meas))
