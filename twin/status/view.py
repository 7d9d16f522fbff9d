"""What ``twin status`` and ``twin up`` print of a rig's status: a text table and JSON."""

from __future__ import annotations

import json
from dataclasses import asdict
from typing import Any

from twin.status.observer import RigStatus


def to_json(rigs: list[RigStatus]) -> str:
    return json.dumps([asdict(r) for r in rigs], indent=1, sort_keys=True)


def _num(v: float | None, fmt: str = ".1f", unit: str = "") -> str:
    return "-" if v is None else f"{v:{fmt}}{unit}"


def _counts(d: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(d.items())) or "0"


def rate_text(rates: dict[str, float], sep: str = ", ") -> str:
    """``name N/s`` of the non-zero rates (one decimal below 10/s)."""
    return (
        sep.join(
            f"{k} {v:.0f}/s" if v >= 10 else f"{k} {v:.1f}/s" for k, v in rates.items() if v > 0
        )
        or "idle"
    )


def alert_text(a: dict[str, Any]) -> str:
    ss = a.get("metrics", {}).get("ss_pct")
    extra = f" SS {ss:.0f} %" if ss is not None else ""
    return f"{a['kind']} {a['state']} ({a['severity']}{extra}): {a['message']}"


def filter_text(r: RigStatus) -> str:
    f = r.filter
    if f is None:
        return "no bit_state seen"
    stale = ", STALE" if f.stale else ""
    return f"{f.mode}{stale}, NIS mean {_num(f.nis_mean, '.2f')}"


def table(rigs: list[RigStatus]) -> str:
    """The human-readable report of ``twin status``."""
    if not rigs:
        return "no live service and no traffic on drill/** during the wait"
    lines = []
    for r in rigs:
        lines.append(f"rig {r.rig_id}")
        head = f"  {'service':<10} {'alive':<5} {'status':<9} {'lag s':>6}  rates; drops; rejects"
        lines.append(head)
        for s in r.services:
            lines.append(
                f"  {s.service:<10} {'yes' if s.alive else 'no':<5} {s.status or '-':<9} "
                f"{_num(s.lag_s, '.2f'):>6}  {rate_text(s.rates_hz)}; drops {_counts(s.drops)}; "
                f"rejects {_counts(s.rejects)}"
                + (f"\n  {'':<10} note: {s.message}" if s.message else "")
            )
        lines.append(f"  topics: {rate_text(r.topic_rates_hz)}")
        lines.append(
            f"  filter: {filter_text(r)}; bit speed measured "
            f"{_num(r.measured_bit_rpm, unit=' rpm')}, estimated "
            f"{_num(r.filter.bit_rpm if r.filter else None, unit=' rpm')}"
        )
        lines.append("  last alert: " + (alert_text(r.last_alert) if r.last_alert else "none seen"))
    return "\n".join(lines)
