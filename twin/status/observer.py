"""What a rig's services are doing, as collected from the Zenoh network.

An ``Observer`` subscribes to ``drill/<rig>/**`` (``*`` for every rig) and keeps, per rig:
message rates per topic over a sliding window, the first and last health report of each
service (counter rates are their difference over the reports' time), the latest measured
(downhole) and estimated (``bit_state``) bit speed with the filter's mode and innovation
NIS mean, the active alerts and the last one. Live services are those holding a liveliness
token ``drill/<rig>/alive/<service>``; one that holds it but has sent no health report for
``SILENT_AFTER_S`` (while watched) is shown with the status ``silent``.

The stick-slip index (``twin.analysis.stick_slip``) is taken over the estimated bit speed
of the last ``SS_WINDOW_S``, against the surface set point (or the surface speed when the
set point is not measured).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from replay import TransportError, codec
from replay.channels import top_speed_reference_rpm
from replay.player import REPLAY_SERVICE
from replay.service import HEALTH_EVERY_S
from replay.topics import (
    ALERT,
    BIT_STATE,
    DOWNHOLE,
    HEALTH,
    KEY_ROOT,
    SURFACE,
    check_rig_id,
    topic_of_key,
)
from replay.zenoh_io import open_session, service_settings
from twin.analysis.stick_slip import stick_slip_index_pct
from twin.errors import TwinError

SS_WINDOW_S = 20.0  # data time of bit speed behind the computed SS index
RATE_WINDOW_S = 2.0  # wall time behind the live message rates
DROP_PREFIXES = ("dropped", "missed", "lost")
REJECT_PREFIX = "rejected_"
# A live service reports every HEALTH_EVERY_S; twice that without a report while its token
# holds means a stuck or paused process (the token lives in the router until the lease ends).
SILENT_AFTER_S = 2.0 * HEALTH_EVERY_S
SILENT = "silent"
RATE_PREFIXES = ("received", "processed", "published")


def rig_pattern(rig_id: str) -> str:
    """``*`` (every rig) or one checked rig id."""
    return "*" if rig_id in ("*", "all") else check_rig_id(rig_id)


def alive_services(
    session: zenoh.Session, rig_id: str, timeout_s: float = 1.0
) -> set[tuple[str, str]]:
    """(rig, service) of every liveliness token ``drill/<rig>/alive/<service>``."""
    expr = f"{KEY_ROOT}/{rig_pattern(rig_id)}/alive/*"
    try:
        replies = session.liveliness().get(expr, timeout=timeout_s)
        keys = [str(r.ok.key_expr) for r in replies if r.ok is not None]
    except zenoh.ZError as err:
        raise TransportError(f"liveliness query {expr}: {err}") from err
    out = set()
    for k in keys:
        parts = k.split("/")
        if len(parts) == 4:
            out.add((parts[1], parts[3]))
    return out


@dataclass(frozen=True)
class ServiceStatus:
    rig_id: str
    service: str
    alive: bool
    status: str | None = None  # of the last health report, or SILENT
    message: str = ""
    uptime_s: float | None = None
    lag_s: float | None = None
    health_age_s: float | None = None  # wall time since the last report arrived
    rates_hz: dict[str, float] = field(default_factory=dict)  # counter increase per s
    drops: dict[str, int] = field(default_factory=dict)
    rejects: dict[str, int] = field(default_factory=dict)
    counters: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class FilterStatus:
    mode: str
    bit_rpm: float
    bit_rpm_std: float
    nis_mean: float | None
    stale: bool


@dataclass(frozen=True)
class RigStatus:
    rig_id: str
    services: tuple[ServiceStatus, ...]
    topic_rates_hz: dict[str, float]
    measured_bit_rpm: float | None
    filter: FilterStatus | None
    ss_pct: float | None  # computed from the estimates over SS_WINDOW_S
    ss_alert_pct: float | None  # of the active stick-slip alert
    active_alerts: tuple[dict[str, Any], ...]
    last_alert: dict[str, Any] | None
    replay_finished: bool
    invalid: int  # messages on the rig's keys that failed validation


@dataclass
class _Health:
    first: dict[str, Any]
    last: dict[str, Any]
    received_s: float  # monotonic time of the last report


@dataclass
class _Rig:
    """Mutable per-rig state of an observer (guarded by the observer's lock)."""

    arrivals: dict[str, deque[float]] = field(default_factory=dict)
    health: dict[str, _Health] = field(default_factory=dict)
    measured_bit_rpm: float | None = None
    bit_state: dict[str, Any] | None = None
    bit_rpm: deque[tuple[float, float]] = field(default_factory=deque)  # (t_s, rpm)
    srpm: float | None = None
    active: dict[str, dict[str, Any]] = field(default_factory=dict)
    last_alert: dict[str, Any] | None = None
    replay_finished: bool = False
    invalid: int = 0


def counter_rates(first: dict[str, Any], last: dict[str, Any]) -> dict[str, float]:
    """Rates (per s) of the flow counters between two health reports of one service."""
    dt = (last["t_ns"] - first["t_ns"]) / 1e9
    if dt <= 0:
        return {}
    a, b = first.get("counters", {}), last.get("counters", {})
    return {
        k: max(0.0, (v - a.get(k, 0)) / dt)
        for k, v in sorted(b.items())
        if k.startswith(RATE_PREFIXES)
    }


def _ss_pct(samples: Iterable[tuple[float, float]], srpm: float | None) -> float | None:
    rpm = [r for _, r in samples]
    if len(rpm) < 2 or not srpm or srpm <= 0:
        return None
    return stick_slip_index_pct(rpm, srpm)


class Observer:
    """Subscribes to a rig's keys (``*``: all rigs) until ``close``; ``snapshot`` any time."""

    def __init__(
        self, session: zenoh.Session, rig_id: str, rate_window_s: float = RATE_WINDOW_S
    ) -> None:
        self._rig_pattern = rig_pattern(rig_id)
        self._window_s = rate_window_s
        self._lock = threading.Lock()
        self._rigs: dict[str, _Rig] = {}
        self._started = time.monotonic()
        self._sub = session.declare_subscriber(
            f"{KEY_ROOT}/{self._rig_pattern}/**", self._on_sample
        )

    def close(self) -> None:
        self._sub.undeclare()

    @property
    def replay_finished(self) -> bool:
        with self._lock:
            return any(r.replay_finished for r in self._rigs.values())

    def _on_sample(self, sample: zenoh.Sample) -> None:
        k = str(sample.key_expr)
        parts = k.split("/")
        if len(parts) < 3 or parts[2] == "meta":
            return
        rig_id = parts[1]
        t = topic_of_key(rig_id, k)
        if t is None:
            return
        now = time.monotonic()
        msg = codec.parse(t.name, sample.payload.to_bytes())
        label = t.name if not t.per_service else f"{t.name}/{parts[-1]}"
        with self._lock:
            rig = self._rigs.setdefault(rig_id, _Rig())
            arrivals = rig.arrivals.setdefault(label, deque())
            arrivals.append(now)
            while arrivals and arrivals[0] < now - self._window_s:
                arrivals.popleft()
            if isinstance(msg, codec.Reject):
                rig.invalid += 1
                return
            self._take(rig, t.name, dict(msg.fields), now)

    def _take(self, rig: _Rig, topic: str, f: dict[str, Any], now: float) -> None:
        if topic == DOWNHOLE.name and f.get("rpm") is not None:
            rig.measured_bit_rpm = float(f["rpm"])
        elif topic == SURFACE.name:
            rig.srpm = float(top_speed_reference_rpm(f))
        elif topic == BIT_STATE.name:
            rig.bit_state = f
            t_s = f["t_ns"] / 1e9
            rig.bit_rpm.append((t_s, float(f["bit_rpm"])))
            while rig.bit_rpm and rig.bit_rpm[0][0] < t_s - SS_WINDOW_S:
                rig.bit_rpm.popleft()
        elif topic == ALERT.name:
            rig.last_alert = f
            if f["state"] == "cleared":
                rig.active.pop(f["id"], None)
            else:
                rig.active[f["id"]] = f
        elif topic == HEALTH.name:
            name = f["service"]
            h = rig.health.get(name)
            rig.health[name] = _Health(h.first if h else f, f, now)
            if name == REPLAY_SERVICE and f["status"] == "finished":
                rig.replay_finished = True

    def snapshot(self, alive: set[tuple[str, str]] | None = None) -> list[RigStatus]:
        """Status of every rig seen (and of every rig with a live service in ``alive``)."""
        now = time.monotonic()
        alive = alive or set()
        span = max(1e-3, min(self._window_s, now - self._started))
        with self._lock:
            names = sorted(set(self._rigs) | {r for r, _ in alive})
            return [self._rig_status(r, self._rigs.get(r, _Rig()), alive, now, span) for r in names]

    def _rig_status(
        self, rig_id: str, rig: _Rig, alive: set[tuple[str, str]], now: float, span: float
    ) -> RigStatus:
        services = sorted({s for r, s in alive if r == rig_id} | set(rig.health))
        rows = []
        watched_s = now - self._started
        for name in services:
            h = rig.health.get(name)
            is_alive = (rig_id, name) in alive
            if h is None:
                silent = is_alive and watched_s >= SILENT_AFTER_S
                rows.append(
                    ServiceStatus(
                        rig_id,
                        name,
                        alive=True,
                        status=SILENT if silent else None,
                        message=f"no health report in {watched_s:.1f} s of watching"
                        if silent
                        else "",
                    )
                )
                continue
            c = dict(h.last.get("counters", {}))
            age_s = now - h.received_s
            silent = is_alive and h.last["status"] != "finished" and age_s > SILENT_AFTER_S
            rows.append(
                ServiceStatus(
                    rig_id,
                    name,
                    alive=is_alive,
                    status=SILENT if silent else h.last["status"],
                    message=f"last health report {age_s:.1f} s ago (it said "
                    f"{h.last['status']}: {h.last.get('message', '')})"
                    if silent
                    else h.last.get("message", ""),
                    uptime_s=h.last.get("uptime_s"),
                    lag_s=h.last.get("lag_s"),
                    health_age_s=age_s,
                    rates_hz=counter_rates(h.first, h.last),
                    drops={k: v for k, v in c.items() if k.startswith(DROP_PREFIXES) and v},
                    rejects={k: v for k, v in c.items() if k.startswith(REJECT_PREFIX) and v},
                    counters=c,
                )
            )
        rates = {
            label: sum(1 for t in arr if t >= now - span) / span
            for label, arr in sorted(rig.arrivals.items())
        }
        bs = rig.bit_state
        filt = None
        if bs is not None:
            filt = FilterStatus(
                mode=bs["mode"],
                bit_rpm=bs["bit_rpm"],
                bit_rpm_std=bs["bit_rpm_std"],
                nis_mean=bs["innovation"].get("nis_mean"),
                stale=bool(bs.get("stale", False)),
            )
        ss_alert = [
            a["metrics"]["ss_pct"]
            for a in rig.active.values()
            if a["kind"] == "stick_slip" and "ss_pct" in a.get("metrics", {})
        ]
        return RigStatus(
            rig_id=rig_id,
            services=tuple(rows),
            topic_rates_hz=rates,
            measured_bit_rpm=rig.measured_bit_rpm,
            filter=filt,
            ss_pct=_ss_pct(rig.bit_rpm, rig.srpm),
            ss_alert_pct=max(ss_alert) if ss_alert else None,
            active_alerts=tuple(rig.active.values()),
            last_alert=rig.last_alert,
            replay_finished=rig.replay_finished,
            invalid=rig.invalid,
        )


def observe(
    connect: list[str] | None, config_file: str | None, rig_id: str, wait_s: float
) -> list[RigStatus]:
    """Join the router, watch for ``wait_s`` and report every rig (a TransportError when no
    router answers)."""
    if not wait_s >= 0:
        raise TwinError(f"--wait must be >= 0 s, got {wait_s!r}")
    settings = service_settings(connect, config_file)
    try:
        session = open_session(settings)
    except TransportError as err:
        raise TransportError(
            f"no Zenoh router answers ({settings.describe()}): start one (twin router, "
            f"twin up) or give --connect ENDPOINT ({err})"
        ) from err
    try:
        observer = Observer(session, rig_id, rate_window_s=max(wait_s, 1e-3))
        try:
            time.sleep(wait_s)
            alive = alive_services(session, rig_id)
            return observer.snapshot(alive)
        finally:
            observer.close()
    finally:
        session.close()
