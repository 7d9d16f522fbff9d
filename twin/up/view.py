"""What ``twin up`` shows of a rig while it runs: a terminal view or a compact line."""

from __future__ import annotations

from replay.topics import BIT_STATE
from twin.status import RigStatus, alert_text, filter_text, rate_text

REFRESH_S = 0.5
LINE_EVERY_S = 5.0


def view_lines(r: RigStatus, header: str) -> list[str]:
    f = r.filter
    est = "-" if f is None else f"{f.bit_rpm:.1f} ± {f.bit_rpm_std:.1f} rpm"
    meas = "-" if r.measured_bit_rpm is None else f"{r.measured_bit_rpm:.1f} rpm"
    ss_alert = "-" if r.ss_alert_pct is None else f"{r.ss_alert_pct:.0f} %"
    ss_est = "-" if r.ss_pct is None else f"{r.ss_pct:.0f} %"
    rates = rate_text(r.topic_rates_hz, "  ")
    lines = [
        header,
        f"bit speed   measured {meas}   estimated {est}   ({filter_text(r)})",
        f"stick-slip  SS {ss_alert} (alert)   {ss_est} (estimates, last 20 s)",
        "alerts      " + ("; ".join(alert_text(a)[:90] for a in r.active_alerts) or "none active"),
        f"rates       {rates}",
    ]
    for s in r.services:
        drops = sum(s.drops.values())
        rejects = sum(s.rejects.values())
        lines.append(
            f"  {s.service:<8} {s.status or '-':<9} drops {drops:<6} rejects {rejects:<6}"
            + (f" {s.message[:60]}" if s.message else "")
        )
    return lines


def compact_line(r: RigStatus, elapsed_s: float) -> str:
    f = r.filter
    est = "-" if f is None else f"{f.bit_rpm:.0f}"
    meas = "-" if r.measured_bit_rpm is None else f"{r.measured_bit_rpm:.0f}"
    ss = "-" if r.ss_alert_pct is None else f"{r.ss_alert_pct:.0f}%"
    alerts = ",".join(sorted({a["kind"] for a in r.active_alerts})) or "none"
    drops = sum(sum(s.drops.values()) for s in r.services)
    rejects = sum(sum(s.rejects.values()) for s in r.services)
    bs = r.topic_rates_hz.get(BIT_STATE.name, 0.0)
    return (
        f"[{elapsed_s:6.1f} s] bit rpm meas {meas} est {est}; SS {ss}; alerts {alerts}; "
        f"bit_state {bs:.0f}/s; drops {drops}; rejects {rejects}"
    )
