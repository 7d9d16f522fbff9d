"""Messages of the estimator: ``bit_state`` (and its smoothed twin) and ``health``.

A stale ``bit_state`` (``stale: true``) is what the twin publishes while no surface input
arrives: the last estimate, with ``stale_s`` the time since it, its time stamp advanced by
that age, ``innovation`` empty (no update) and ``mode`` surface-only (no downhole data used
either). Its spread grows with the age towards what the bit did recently:

    var(age) = std0**2 + spread**2 * min(1, age / horizon)

``std0`` the last estimate's std, ``spread`` the standard deviation of the recent
estimates, ``horizon`` one torsional travel time (after which the bit may be anywhere in
its recent range: the string no longer remembers the last measured top speed).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

from twin.estimate.output import RESOLVE_FRACTION_OF_TRAVEL, BitEstimate, Innovation
from twin.estimate.smoother import SmoothedEstimate

RPM_LIMIT = 1000.0  # the schema's physical limit


def _innovation(i: Innovation) -> dict[str, Any]:
    return {"nis": i.nis, "dof": i.dof, "nis_mean": i.nis_mean, "window_n": i.window_n}


def _rpm(v: float) -> float:
    return max(-RPM_LIMIT, min(RPM_LIMIT, v))


def bit_state_fields(e: BitEstimate, model: str) -> dict[str, Any]:
    return {
        "t_ns": e.t_ns,
        "bit_rpm": _rpm(e.bit_rpm),
        "bit_rpm_std": e.bit_rpm_std,
        "tob_nm": e.tob_nm,
        "tob_nm_std": e.tob_nm_std,
        "mode": e.mode,
        "innovation": {
            **_innovation(e.innovation),
            "sensors": {k: _innovation(v) for k, v in sorted(e.sensors.items())},
        },
        "stick_slip_resolved": e.resolved,
        "model": model,
    }


def stale_bit_state_fields(
    e: BitEstimate,
    model: str,
    age_s: float,
    spread_rpm: float,
    spread_nm: float,
    horizon_s: float,
) -> dict[str, Any]:
    """The last estimate ``age_s`` later, flagged stale, its std grown (module doc)."""
    grow = min(1.0, max(age_s, 0.0) / horizon_s) if horizon_s > 0 else 1.0
    fields = bit_state_fields(e, model)
    fields.update(
        t_ns=e.t_ns + int(max(age_s, 0.0) * 1e9),
        bit_rpm_std=math.sqrt(e.bit_rpm_std**2 + spread_rpm**2 * grow),
        tob_nm_std=math.sqrt(e.tob_nm_std**2 + spread_nm**2 * grow),
        mode="surface-only",
        innovation={"nis": 0.0, "dof": 0},
        stale=True,
        stale_s=max(age_s, 0.0),
    )
    return fields


def smoothed_fields(s: SmoothedEstimate, model: str) -> dict[str, Any]:
    return {
        "t_ns": s.t_ns,
        "bit_rpm": _rpm(s.bit_rpm),
        "bit_rpm_std": s.bit_rpm_std,
        "tob_nm": s.tob_nm,
        "tob_nm_std": s.tob_nm_std,
        "mode": s.mode,
        "innovation": {"nis": 0.0, "dof": 0},
        "model": model,
    }


def resolution_note(travel_s: float, interval_s: float | None) -> str:
    if interval_s is None or not math.isfinite(travel_s):
        return ""
    need = RESOLVE_FRACTION_OF_TRAVEL * travel_s
    if interval_s <= need:
        return ""
    return (
        f"surface samples every {interval_s:.3g} s cannot resolve stick-slip "
        f"(needs <= {need:.3g} s for a {travel_s:.3g} s torsional travel time): "
        "the bit estimate is the model's prediction with its spread"
    )


def health_fields(
    service: str,
    t_ns: int | None,
    counters: Mapping[str, int],
    decoder_counts: Mapping[str, Mapping[str, int]],
    resolved: bool,
    travel_s: float,
    interval_s: float | None,
    *,
    finished: bool = False,
    uptime_s: float | None = None,
    lag_s: float | None = None,
    input_age_s: float | None = None,
    extra: str = "",
    info: str = "",
) -> dict[str, Any]:
    """A health message: status from re-initializations and resolution, all counters;
    ``extra`` degrades the status, ``info`` (what happened, e.g. the last gap) does not."""
    flat = {k.replace(" ", "_"): int(v) for k, v in counters.items()}
    for topic, c in decoder_counts.items():
        for reason, n in c.items():
            flat[f"{'received' if reason == 'accepted' else 'rejected_' + reason}_{topic}"] = n
    notes = [n for n in (resolution_note(travel_s, interval_s), extra) if n]
    status = "finished" if finished else ("degraded" if notes or not resolved else "ok")
    notes += [info] if info else []
    fields: dict[str, Any] = {
        "t_ns": int(t_ns if t_ns is not None else time.time_ns()),
        "service": service,
        "status": status,
        "counters": flat,
    }
    if notes:
        fields["message"] = "; ".join(notes)
    if uptime_s is not None:
        fields["uptime_s"] = max(uptime_s, 0.0)
    if lag_s is not None:
        fields["lag_s"] = max(lag_s, 0.0)
    if input_age_s is not None:
        fields["input_age_s"] = max(input_age_s, 0.0)
    return fields
