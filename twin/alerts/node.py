"""The alert node as one pure step: ``step(state, message) -> (state, alerts)``.

Messages are validated ``replay.codec.Message`` of the topics ``surface``, ``downhole`` and
``bit_state``; alerts are field dicts of the ``alert`` schema. Sources (``bit_source``):

* ``auto``: the bit speed is the measured downhole speed while it arrives, else the twin's
  estimate; TOB is the twin's estimate while it arrives, else the downhole torque.
* ``downhole`` / ``bit_state``: only that source.

A source counts as arriving when its last sample is at most ``source_timeout_s`` older than
the sample at hand. Downhole samples flagged ``spike`` are skipped. Time advances with the
bit speed samples: each one may trigger an evaluation (every ``eval_every_s``).

Gaps (``twin.gaps``): a bit speed sample more than ``gap_bound_s`` of the measured stick-slip
period away from the previous one (either way) is a restart: the stick-slip and formation
windows start empty, so no index or baseline mixes data across the pause; a raised stick-slip
alert is cleared at the last sample before the gap (its message says so). The node counts
the gaps and keeps the recent ones (``NodeState.gaps``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from replay.channels import BIT_SPEED, DOWNHOLE_TORQUE, DOWNHOLE_WOB
from replay.codec import Message
from replay.repair import SPIKE_FLAG
from replay.units import RAD_S_PER_RPM
from twin.alerts import AlertError, formation, stickslip
from twin.alerts.formation import FormationEvent, FormationSettings, FormationState
from twin.alerts.operating import Operating, OperatingSettings
from twin.alerts.stickslip import CLASSES, Evaluation, StickSlipSettings, StickSlipState
from twin.analysis.stability import StabilityMap
from twin.frozen import evolve
from twin.gaps import Gap, gap_bound_s, kept

BIT_SOURCES = ("auto", "downhole", "bit_state")
SEVERITY = {"none": "info", "mild": "info", "moderate": "warning", "severe": "critical"}
STICK_SLIP = "stick_slip"
FORMATION_CHANGE = "formation_change"


@dataclass(frozen=True)
class AlertSettings:
    stick_slip: StickSlipSettings = field(default_factory=StickSlipSettings)
    formation: FormationSettings = field(default_factory=FormationSettings)
    operating: OperatingSettings = field(default_factory=OperatingSettings)
    bit_source: str = "auto"
    source_timeout_s: float = 2.0
    service: str = "alerts"

    def __post_init__(self) -> None:
        if self.bit_source not in BIT_SOURCES:
            raise AlertError(
                f"bit source must be one of {', '.join(BIT_SOURCES)}, got {self.bit_source!r}"
            )


@dataclass(frozen=True)
class NodeConfig:
    settings: AlertSettings = field(default_factory=AlertSettings)
    bit_radius_m: float | None = None
    stability_map: StabilityMap | None = None


@dataclass(frozen=True)
class Active:
    """The stick-slip alert instance while it is raised."""

    id: str
    t_raise_ns: int
    klass: int
    last_sent_s: float


@dataclass(frozen=True)
class NodeState:
    config: NodeConfig = field(default_factory=NodeConfig)
    op: Operating = field(default_factory=Operating)
    ss: StickSlipState = field(default_factory=StickSlipState)
    fm: FormationState = field(default_factory=FormationState)
    last_downhole_s: float = -math.inf
    last_bit_state_s: float = -math.inf
    last_omega_rad_s: float | None = None
    active: Active | None = None
    formation_id: str | None = None
    last_speed_ns: int | None = None  # the last bit speed sample
    gap_count: int = 0
    gaps: tuple[Gap, ...] = ()  # the most recent


def _fresh(last_s: float, t_s: float, s: AlertSettings) -> bool:
    return t_s - last_s <= s.source_timeout_s


def step(st: NodeState, msg: Message) -> tuple[NodeState, list[dict[str, Any]]]:
    """Feed one validated message; the alerts it triggers (raised, updated, cleared)."""
    s = st.config.settings
    t_s = msg.t_ns * 1e-9
    f = msg.fields
    if msg.topic == "surface":
        return evolve(st, op=st.op.surface(t_s, f, s.operating)), []
    op = st.op
    speed = tob = None
    stick: float | None = None
    last_dh, last_bs = st.last_downhole_s, st.last_bit_state_s
    if msg.topic == "downhole":
        if SPIKE_FLAG in f.get("flags", ()):
            return st, []
        last_dh = t_s
        if f.get(DOWNHOLE_WOB.field) is not None:
            op = op.downhole_wob(t_s, f[DOWNHOLE_WOB.field], s.operating)
        if s.bit_source != "bit_state":
            speed = BIT_SPEED.to_si(f[BIT_SPEED.field])
        if f.get(DOWNHOLE_TORQUE.field) is not None and (
            s.bit_source == "downhole" or (s.bit_source == "auto" and not _fresh(last_bs, t_s, s))
        ):
            tob = f[DOWNHOLE_TORQUE.field]
    elif msg.topic == "bit_state":
        last_bs = t_s
        if s.bit_source == "bit_state" or (s.bit_source == "auto" and not _fresh(last_dh, t_s, s)):
            speed = f["bit_rpm"] * RAD_S_PER_RPM
            if f.get("stick_probability") is not None:
                stick = 1.0 if f["stick_probability"] > 0.5 else 0.0
        if s.bit_source != "downhole":
            tob = f["tob_nm"]
    else:
        return st, []
    out: list[dict[str, Any]] = []
    if speed is not None:
        st, out = _restart_on_gap(st, msg.t_ns)
    omega = speed if speed is not None else st.last_omega_rad_s
    fm, ss = st.fm, st.ss
    wob = f.get(DOWNHOLE_WOB.field) if msg.topic == "downhole" else None
    wob = wob if wob is not None else op.wob_n
    if tob is not None and wob is not None and omega is not None:
        fm = formation.push(fm, t_s, tob, wob, omega)
    if speed is not None:
        if stick is None:
            thr = stickslip.stick_threshold_rad_s(op.srpm_rad_s or 0.0, s.stick_slip)
            stick = 1.0 if abs(speed) < thr else 0.0
        ss = stickslip.push(ss, t_s, speed, stick)
    st = evolve(
        st,
        op=op,
        fm=fm,
        ss=ss,
        last_downhole_s=last_dh,
        last_bit_state_s=last_bs,
        last_omega_rad_s=omega,
        last_speed_ns=msg.t_ns if speed is not None else st.last_speed_ns,
    )
    if speed is None or t_s < ss.next_eval_s:
        return st, out
    st, alerts = _evaluate(st, msg.t_ns)
    return st, out + alerts


def _restart_on_gap(st: NodeState, t_ns: int) -> tuple[NodeState, list[dict[str, Any]]]:
    """The node with empty windows when bit speed sample ``t_ns`` comes after a gap (and the
    clear of a raised stick-slip alert), else as it is."""
    last = st.last_speed_ns
    if last is None or abs(t_ns - last) * 1e-9 <= gap_bound_s(st.ss.period_s):
        return st, []
    gap = Gap(last, t_ns)
    out: list[dict[str, Any]] = []
    if st.active is not None and st.ss.last is not None:
        alert = _ss_fields(st, st.ss.last, st.active, "cleared", last)
        alert["message"] = f"cleared: {abs(gap.duration_s):.1f} s without data (gap)"
        out.append(alert)
    fresh = evolve(
        st,
        ss=StickSlipState(),
        fm=FormationState(),
        active=None,
        gap_count=st.gap_count + 1,
        gaps=kept(st.gaps, gap),
    )
    return fresh, out


def _evaluate(st: NodeState, t_ns: int) -> tuple[NodeState, list[dict[str, Any]]]:
    s = st.config.settings
    t_s = t_ns * 1e-9
    before = st.ss.last
    ss = stickslip.evaluate(st.ss, t_s, st.op.srpm_rad_s, st.op.t_change_s, s.stick_slip)
    st = evolve(st, ss=ss)
    out: list[dict[str, Any]] = []
    ev = ss.last
    if ev is not None and ev is not before:
        st, alert = _stick_slip_alert(st, ev, t_ns)
        if alert:
            out.append(alert)
    if st.op.drilling(s.operating) and st.op.srpm_rad_s is not None:
        fm, event = formation.evaluate(
            st.fm,
            t_s,
            (int(ss.klass >= s.stick_slip.raise_level), st.op.t_change_s),
            ss.period_s or ss.window_s(s.stick_slip),
            formation.Drilling(
                st.op.srpm_rad_s,
                stickslip.stick_threshold_rad_s(st.op.srpm_rad_s, s.stick_slip),
                st.config.bit_radius_m,
                st.op.rop_m_s.value,
                st.op.depth_m,
            ),
            s.formation,
        )
        st = evolve(st, fm=fm)
        if event is not None:
            st, alert = _formation_alert(st, event, t_ns)
            out.append(alert)
    return st, out


def _stick_slip_alert(
    st: NodeState, ev: Evaluation, t_ns: int
) -> tuple[NodeState, dict[str, Any] | None]:
    s = st.config.settings
    on = ev.klass >= s.stick_slip.raise_level and st.op.drilling(s.operating)
    act = st.active
    if act is None and not on:
        return st, None
    if act is None:
        act = Active(f"{STICK_SLIP}-{t_ns}", t_ns, ev.klass, ev.t_s)
        state = "raised"
    elif not on:
        state = "cleared"
    elif ev.klass != act.klass or ev.t_s - act.last_sent_s >= s.stick_slip.update_every_s:
        state = "updated"
    else:
        return st, None
    alert = _ss_fields(st, ev, act, state, t_ns)
    new_active = None if state == "cleared" else evolve(act, klass=ev.klass, last_sent_s=ev.t_s)
    return evolve(st, active=new_active), alert


def _ss_fields(st: NodeState, ev: Evaluation, act: Active, state: str, t_ns: int) -> dict[str, Any]:
    s = st.config.settings
    name = CLASSES[ev.klass]
    metrics = ev.metrics()
    wob = st.op.wob_n
    if wob is not None:
        metrics["wob_n"] = wob
    period = f", period {1.0 / ev.freq_hz:.2f} s" if ev.freq_hz else ""
    text = (
        f"stick-slip {name}: SS {ev.ss_pct:.0f} % ({s.stick_slip.convention}){period}, "
        f"stick {ev.stick_fraction:.0%}, SRPM {ev.srpm_rad_s / RAD_S_PER_RPM:.1f} rpm"
    )
    if wob is not None:
        text += f", WOB {wob:.4g} N"
    alert: dict[str, Any] = {
        "t_ns": t_ns,
        "id": act.id,
        "kind": STICK_SLIP,
        "severity": SEVERITY[name],
        "state": state,
        "message": ("cleared: " if state == "cleared" else "") + text,
        "metrics": metrics,
        "source": s.service,
        "t_raise_ns": act.t_raise_ns,
        "ss_class": name,
        "convention": s.stick_slip.convention,
        "depth_m": st.op.depth_m,
    }
    smap = st.config.stability_map
    if smap is not None and wob is not None and state != "cleared":
        adv = stickslip.advice(smap, ev.srpm_rad_s / RAD_S_PER_RPM, wob)
        alert["advice"] = adv
        if adv:
            alert["message"] += "; " + " or ".join(a["text"] for a in adv)
    return alert


def _formation_alert(
    st: NodeState, ev: FormationEvent, t_ns: int
) -> tuple[NodeState, dict[str, Any]]:
    s = st.config.settings
    if ev.state == "raised" or st.formation_id is None:
        fid = f"{FORMATION_CHANGE}-{t_ns}"
    else:
        fid = st.formation_id
    metrics: dict[str, float] = {
        "confidence": ev.confidence,
        "change_age_s": ev.t_s - ev.t_change_s,
    }
    for name, q in ev.quantities.items():
        for k, v in q.items():
            metrics[f"{name}_{k}"] = v
    parts = [
        f"{n} {q['change_pct']:+.0f} % ({q['before']:.4g} -> {q['after']:.4g})"
        for n, q in ev.quantities.items()
        if n in ev.changed and "change_pct" in q
    ]
    if ev.state == "raised":
        text = (
            f"formation change {ev.t_s - ev.t_change_s:.1f} s ago: "
            + (", ".join(parts) or "drilling response changed")
            + f" (confidence {ev.confidence:.2f})"
        )
    else:
        mu = ev.quantities.get(ev.mu_name, {}).get("after")
        text = "new formation learnt" + (f": {ev.mu_name} = {mu:.4g}" if mu is not None else "")
    alert: dict[str, Any] = {
        "t_ns": t_ns,
        "id": fid,
        "kind": FORMATION_CHANGE,
        "severity": "warning" if ev.state == "raised" else "info",
        "state": ev.state,
        "message": text,
        "metrics": metrics,
        "source": s.service,
        "t_raise_ns": int(fid.rsplit("-", 1)[1]),
        "depth_m": ev.depth_m,
        "changed": list(ev.changed),
    }
    return evolve(st, formation_id=fid if ev.state == "raised" else None), alert
