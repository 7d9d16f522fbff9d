"""The operating point (SRPM, WOB, depth, ROP) and its set-point changes, from the streams.

SRPM is the surface speed set point when the surface stream carries one, else a moving
mean of the surface speed (samples flagged ``spike`` left out). WOB is the surface
(applied) WOB when measured, else the downhole WOB. A set-point change is a move of SRPM or
WOB by more than ``tolerance_rel`` of the reference operating point; it marks the time from
which both detectors start afresh. Without a set point the move is read on a faster mean
of the surface speed (``fast_tau_s``): the slow one that gives SRPM still creeps toward a
new speed for several of its time constants after the top drive got there, and each 5 %
of that creep would count as one more change.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from replay.channels import (
    BIT_DEPTH,
    ROP,
    SETPOINT,
    SURFACE_WOB,
    TOP_SPEED,
    top_speed_reference,
)
from replay.repair import SPIKE_FLAG
from replay.units import RAD_S_PER_RPM
from twin.frozen import evolve

M_H_PER_M_S = 3600.0
MIN_WOB_TOLERANCE_N = 1.0


@dataclass(frozen=True)
class Ema:
    """First-order moving mean with time constant ``tau_s`` on irregular samples."""

    value: float | None = None
    t_s: float | None = None

    def update(self, t_s: float, x: float, tau_s: float) -> Ema:
        if self.value is None or self.t_s is None:
            return Ema(x, t_s)
        a = 1.0 - math.exp(-max(0.0, t_s - self.t_s) / tau_s)
        return Ema(self.value + a * (x - self.value), t_s)


@dataclass(frozen=True)
class OperatingSettings:
    tau_s: float = 2.0  # moving mean of measured speed, WOB and ROP
    fast_tau_s: float = 0.5  # moving mean of measured speed that set-point moves are read on
    tolerance_rel: float = 0.05  # a set-point change moves SRPM or WOB by more than this
    min_srpm_rpm: float = 1.0  # slower than this the string is not drilling
    reference_tau_s: float = 10.0  # the reference operating point follows this slowly


@dataclass(frozen=True)
class Operating:
    setpoint_rad_s: float | None = None
    top_rad_s: Ema = Ema()
    top_fast_rad_s: Ema = Ema()
    wob_surface_n: Ema = Ema()
    wob_downhole_n: Ema = Ema()
    rop_m_s: Ema = Ema()
    depth_m: float | None = None
    ref_srpm_rad_s: float | None = None
    ref_wob_n: float | None = None
    t_change_s: float = -math.inf  # last set-point change
    t_ref_s: float = 0.0  # last update of the reference operating point

    @property
    def srpm_rad_s(self) -> float | None:
        return top_speed_reference(self.setpoint_rad_s, self.top_rad_s.value)

    @property
    def wob_n(self) -> float | None:
        if self.wob_surface_n.value is not None:
            return self.wob_surface_n.value
        return self.wob_downhole_n.value

    @property
    def moved_rad_s(self) -> float | None:
        """The surface speed that set-point moves are read on."""
        return top_speed_reference(self.setpoint_rad_s, self.top_fast_rad_s.value)

    def surface(self, t_s: float, fields: Mapping[str, Any], s: OperatingSettings) -> Operating:
        new: dict[str, Any] = {}
        if SPIKE_FLAG not in fields.get("flags", ()):
            top = TOP_SPEED.to_si(fields[TOP_SPEED.field])
            new["top_rad_s"] = self.top_rad_s.update(t_s, top, s.tau_s)
            new["top_fast_rad_s"] = self.top_fast_rad_s.update(t_s, top, s.fast_tau_s)
        if (setpoint := fields.get(SETPOINT.field)) is not None:
            new["setpoint_rad_s"] = SETPOINT.to_si(setpoint)
        if (wob := fields.get(SURFACE_WOB.field)) is not None:
            new["wob_surface_n"] = self.wob_surface_n.update(t_s, wob, s.tau_s)
        if (rop := fields.get(ROP.field)) is not None:
            new["rop_m_s"] = self.rop_m_s.update(t_s, rop / M_H_PER_M_S, s.tau_s)
        if (depth := fields.get(BIT_DEPTH.field)) is not None:
            new["depth_m"] = float(depth)
        return evolve(self, **new).checked(t_s, s)

    def downhole_wob(self, t_s: float, wob_n: float, s: OperatingSettings) -> Operating:
        op = evolve(self, wob_downhole_n=self.wob_downhole_n.update(t_s, wob_n, s.tau_s))
        return op.checked(t_s, s)

    def checked(self, t_s: float, s: OperatingSettings) -> Operating:
        """Record a set-point change when SRPM or WOB left the reference operating point.

        Otherwise the reference follows the operating point slowly (``reference_tau_s``), so
        the tail of a ramp or a slow drift is never taken for a step.
        """
        srpm, wob = self.moved_rad_s, self.wob_n
        moved = False
        if srpm is not None:
            ref = self.ref_srpm_rad_s
            tol = max(s.tolerance_rel * abs(ref or 0.0), s.min_srpm_rpm * RAD_S_PER_RPM)
            moved |= ref is None or abs(srpm - ref) > tol
        if wob is not None:
            ref = self.ref_wob_n
            tol = max(s.tolerance_rel * abs(ref or 0.0), MIN_WOB_TOLERANCE_N)
            moved |= ref is None or abs(wob - ref) > tol
        if moved:
            return evolve(self, ref_srpm_rad_s=srpm, ref_wob_n=wob, t_change_s=t_s, t_ref_s=t_s)
        a = 1.0 - math.exp(-max(0.0, t_s - self.t_ref_s) / s.reference_tau_s)
        return evolve(
            self,
            ref_srpm_rad_s=_toward(self.ref_srpm_rad_s, srpm, a),
            ref_wob_n=_toward(self.ref_wob_n, wob, a),
            t_ref_s=t_s,
        )

    def drilling(self, s: OperatingSettings) -> bool:
        srpm = self.srpm_rad_s
        return srpm is not None and srpm >= s.min_srpm_rpm * RAD_S_PER_RPM


def _toward(ref: float | None, x: float | None, a: float) -> float | None:
    if ref is None or x is None:
        return x if ref is None else ref
    return ref + a * (x - ref)
