"""Replay of an MCAP log onto Zenoh with the log's own timing scaled by a rate.

Every topic except ``truth`` (unless asked) goes to ``drill/<rig-id>/<suffix>`` as the
log's JSON bytes, unchanged, with a per-key sequence number attachment (``replay.topics``).
Publishers are reliable with blocking congestion control, so a fast replay slows down to
what the subscribers take instead of dropping. The log's ``rig`` and ``scenario`` metadata
are announced on ``drill/<rig-id>/meta/<name>`` before the first message and served there
to later queries. At the end a ``health`` message of service
``replay`` with status ``finished`` tells how many samples went to each topic, so a
recorder can also detect loss at the tail. With ``--loop`` every pass shifts the sample
times (in ``log_time`` and in the payload ``t_ns``) by the log's span, keeping time
increasing for the consumers. The replay runs on ``replay.service`` (no liveliness token,
no periodic health: its one health message is the final one).

A put reaches nobody when the session is cut off from its router (Zenoh's ``put`` succeeds
anyway; ``replay.zenoh_io.RouterLink`` watches the transport) or when its publisher has no
matching subscriber (a client does not even send it). The replay says so when it starts to
nobody (after waiting ``wait_subscriber_s`` for subscribers), at every loss and return of
the router or of the subscribers, and counts each such put by topic: the final line and the
final health carry the counts.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from tqdm import tqdm

from replay import ReplayError, codec
from replay.mcaplog import Log, LogMessage, read_log
from replay.service import Runtime, ServiceSettings, Worker, health_message
from replay.topics import HEALTH, TRUTH, encode_seq, key, meta_key, topic
from replay.zenoh_io import RouterLink, json_encoding

REPLAY_SERVICE = "replay"
# The replay wakes at most once a tick and sends everything due by then: a burst costs the
# network threads of every process on the path one wake-up, not one per sample (at 2000
# samples/s a subscriber's CPU per sample falls about 5x). Samples go out late by less
# than a tick, never early.
PACING_TICK_S = 0.005
# A turn sends this many samples or sleeps this long at most, so the keep-alive goes on.
BATCH = 256
TURN_MAX_S = 0.5


@dataclass(frozen=True)
class ReplaySettings:
    rig_id: str
    rate: float | None = 1.0  # None: as fast as the subscribers take it
    loop: bool = False
    start_s: float | None = None  # window, seconds from the log's first message
    end_s: float | None = None
    with_truth: bool = False
    wait_subscriber_s: float = 2.0
    progress: bool = True

    def __post_init__(self) -> None:
        if self.rate is not None and not (self.rate > 0 and math.isfinite(self.rate)):
            raise ReplayError(f"--rate must be > 0 or 'max', got {self.rate!r}")


def parse_rate(text: str) -> float | None:
    if text.lower() == "max":
        return None
    try:
        return float(text)
    except ValueError:
        raise ReplayError(f"--rate must be a number or 'max', got {text!r}") from None


@dataclass(frozen=True)
class ReplayReport:
    published: dict[str, int]
    log_span_s: float  # data time covered by what was published
    wall_s: float  # time spent publishing
    loops: int
    skipped: dict[str, int] = field(default_factory=dict)  # not publishable, by reason
    cut_off: dict[str, int] = field(default_factory=dict)  # put while no router, by topic
    no_subscriber: dict[str, int] = field(default_factory=dict)  # put to nobody, by topic
    router_outages_s: tuple[float, ...] = ()  # how long each loss of the router lasted

    @property
    def realtime_factor(self) -> float:
        return self.log_span_s / self.wall_s if self.wall_s > 0 else math.inf

    @property
    def unreached(self) -> int:
        """Puts that reached no subscriber: while cut off from the router or to nobody."""
        return sum(self.cut_off.values()) + sum(self.no_subscriber.values())

    def loss_text(self) -> str:
        line = f"of which {self.unreached} while no router or subscriber was reachable"
        parts = []
        if self.router_outages_s:
            parts.append(
                f"{sum(self.cut_off.values())} cut off from the router in "
                f"{len(self.router_outages_s)} outage(s) of "
                + ", ".join(f"{d:.2f}" for d in self.router_outages_s)
                + " s"
            )
        if self.no_subscriber:
            parts.append(f"{sum(self.no_subscriber.values())} with no subscriber")
        return line + (f" ({'; '.join(parts)})" if parts else "")

    def counters(self) -> dict[str, int]:
        """The final health's counters: what went out, by topic, and what reached nobody."""
        counters = {f"published_{t}": n for t, n in sorted(self.published.items())}
        counters |= {f"cut_off_{t}": n for t, n in sorted(self.cut_off.items())}
        counters |= {f"no_subscriber_{t}": n for t, n in sorted(self.no_subscriber.items())}
        counters["router_outages"] = len(self.router_outages_s)
        counters["router_down_ms"] = round(sum(self.router_outages_s) * 1000)
        return counters

    def text(self) -> str:
        total = sum(self.published.values())
        counts = ", ".join(f"{t} {n}" for t, n in sorted(self.published.items()))
        line = (
            f"published {total} messages ({counts}) covering {self.log_span_s:.1f} s of log "
            f"in {self.wall_s:.2f} s ({self.realtime_factor:.1f}x real time"
            f"{f', {self.loops} passes' if self.loops > 1 else ''}), {self.loss_text()}"
        )
        if self.skipped:
            line += "; skipped " + ", ".join(f"{r} {n}" for r, n in sorted(self.skipped.items()))
        return line


@dataclass(frozen=True)
class _Item:
    key: str
    topic: str
    log_time_ns: int
    data: bytes


def _schedule(log: Log, s: ReplaySettings, skipped: Counter[str]) -> list[_Item]:
    messages = log.in_time_order()
    if not messages:
        return []
    first = messages[0].log_time_ns
    lo = -math.inf if s.start_s is None else first + s.start_s * 1e9
    hi = math.inf if s.end_s is None else first + s.end_s * 1e9
    items = []
    for m in messages:
        if not lo <= m.log_time_ns <= hi or (m.topic == TRUTH.name and not s.with_truth):
            continue
        k = _key_of(s.rig_id, m, skipped)
        if k is not None:
            items.append(_Item(k, m.topic, m.log_time_ns, m.data))
    return items


def _key_of(rig_id: str, m: LogMessage, skipped: Counter[str]) -> str | None:
    try:
        t = topic(m.topic)
    except ReplayError:
        skipped[f"unknown topic {m.topic}"] += 1
        return None
    if not t.per_service:
        return key(rig_id, t.name)
    parsed = codec.parse(m.topic, m.data)
    if isinstance(parsed, codec.Reject):
        skipped[f"invalid {m.topic} ({parsed.reason})"] += 1
        return None
    return key(rig_id, t.name, service=parsed["service"])


def _shifted(data: bytes, offset_ns: int) -> bytes:
    if offset_ns == 0:
        return data
    fields = json.loads(data)
    fields["t_ns"] += offset_ns
    return codec.dumps(fields)


class _Meta:
    """The log's metadata records as JSON objects of strings: announced once on their keys
    (ahead of the data, to the subscribers present) and served to later queries."""

    def __init__(self, session: zenoh.Session, rig_id: str, log: Log) -> None:
        self._session = session
        self._records = {
            meta_key(rig_id, name): json.dumps(dict(record))
            for name, record in log.metadata.items()
        }
        self._queryables = []
        for k, payload in self._records.items():

            def reply(query: zenoh.Query, k: str = k, payload: str = payload) -> None:
                # Ahead of the data queued on the same link (a replay at full speed).
                query.reply(
                    k,
                    payload,
                    encoding=zenoh.Encoding.APPLICATION_JSON,
                    priority=zenoh.Priority.INTERACTIVE_HIGH,
                    express=True,
                )

            self._queryables.append(session.declare_queryable(k, reply))

    def announce(self) -> None:
        for k, payload in self._records.items():
            self._session.put(
                k,
                payload,
                encoding=zenoh.Encoding.APPLICATION_JSON,
                congestion_control=zenoh.CongestionControl.BLOCK,
            )

    def close(self) -> None:
        for q in self._queryables:
            q.undeclare()


def open_log(path: str | Path, say: Callable[[str], None] = print) -> Log:
    """Read a log tolerantly; a truncated or damaged one is reported through ``say``."""
    log = read_log(path)
    if log.damage or not log.complete or log.lost():
        say(log.report())
    return log


def replay_log(
    log: Log,
    session: zenoh.Session,
    settings: ReplaySettings,
    stop: threading.Event | None = None,
    say: Callable[[str], None] | None = None,
) -> ReplayReport:
    """Publish a log on ``session`` until it ends (or ``stop`` is set) and report; ``say``
    gets the warnings (nothing subscribes, the router or the subscribers lost and back;
    default: standard error, so they never mix with what a command prints)."""
    skipped: Counter[str] = Counter()
    items = _schedule(log, settings, skipped)
    if not items:
        raise ReplayError(f"{log.path}: no message to replay in the chosen window")
    player = _Player(session, log, settings, items, dict(skipped), say or _to_stderr)
    service = ServiceSettings(settings.rig_id, REPLAY_SERVICE, health_every_s=None, token=False)
    Runtime(session, service, player).run(stop or threading.Event())
    return player.report()


class _Reach:
    """Whether a put can reach anyone now: the router link and each publisher's matching
    status, both kept up to date by Zenoh's listeners; the replay's thread reads the flags
    at every put and says what changed once a turn (``changes``)."""

    def __init__(self, session: zenoh.Session) -> None:
        self.link = RouterLink(session)
        self._matching: dict[str, bool] = {}
        self._listeners: list[zenoh.MatchingListener] = []
        self._router_said = True
        self._unmatched_said: frozenset[str] = frozenset()
        self._unmatched_since: dict[str, float] = {}  # monotonic time, by key

    def watch(self, k: str, pub: zenoh.Publisher) -> None:
        def on_status(status: zenoh.MatchingStatus) -> None:
            self._matching[k] = status.matching

        self._matching[k] = pub.matching_status.matching
        self._listeners.append(pub.declare_matching_listener(on_status))

    def matching(self, k: str) -> bool:
        return self._matching[k]

    @property
    def everyone(self) -> bool:
        return all(self._matching.values())

    def _unmatched(self) -> frozenset[str]:
        return frozenset(k for k, m in self._matching.items() if not m)

    def start(self, rig_id: str, waited_s: float) -> str | None:
        """The warning at the start when nothing subscribes to the replay's keys, or to
        some of them."""
        now, unmatched = time.monotonic(), self._unmatched()
        self._router_said, self._unmatched_said = self.link.connected, unmatched
        self._unmatched_since = dict.fromkeys(unmatched, now)
        if not unmatched:
            return None
        if unmatched != set(self._matching):
            return _to_nobody("no subscriber for", unmatched)
        return (
            f"warning: nothing subscribes to drill/{rig_id}/* after waiting {waited_s:.1f} s: "
            "the samples go to nobody until a subscriber joins"
        )

    def changes(self) -> list[str]:
        """What changed since last said: the router lost or back, the subscribers of a key
        gone or back (their loss is not said while the router is away: its loss says it)."""
        now, router, unmatched = time.monotonic(), self.link.connected, self._unmatched()
        out = []
        if self._router_said and not router:
            out.append("warning: cut off from the router: the samples go nowhere until it is back")
        elif router and not self._router_said:
            out.append(f"router back after {self.link.outages()[-1]:.2f} s")
        gone, back = unmatched - self._unmatched_said, self._unmatched_said - unmatched
        for k in gone:
            self._unmatched_since[k] = now
        if gone and router:
            out.append(_to_nobody("no subscriber left for", gone))
        if back:
            since = min(self._unmatched_since.pop(k, now) for k in back)
            out.append(f"subscribers back for {', '.join(sorted(back))} after {now - since:.2f} s")
        self._router_said, self._unmatched_said = router, unmatched
        return out

    def close(self) -> None:
        for listener in self._listeners:
            listener.undeclare()
        self.link.close()


def _to_stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _to_nobody(what: str, keys: frozenset[str]) -> str:
    return f"warning: {what} {', '.join(sorted(keys))}: their samples go to nobody"


class _Player(Worker):
    """The publishers of a replay and its schedule, sent a tick's worth at a time."""

    def __init__(
        self,
        session: zenoh.Session,
        log: Log,
        settings: ReplaySettings,
        items: list[_Item],
        skipped: dict[str, int],
        say: Callable[[str], None],
    ) -> None:
        self._session = session
        self._skipped = skipped
        self._say = say
        self._reach = _Reach(session)
        self._cut_off: Counter[str] = Counter()
        self._no_subscriber: Counter[str] = Counter()
        self._outages: tuple[float, ...] = ()
        self._log = log
        self._s = settings
        self._items = items
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._meta: _Meta | None = None
        self._rt: Runtime | None = None
        self._loop_ns = items[-1].log_time_ns - items[0].log_time_ns + 1_000_000
        self._seq: Counter[str] = Counter()
        self._published: Counter[str] = Counter()
        self._next = 0  # index in ``items`` of the next sample
        self._passes = 0
        self._t_first = items[0].log_time_ns
        self._t_last = self._t_first
        self._start = 0.0  # monotonic time of the first sample; 0 before the wait for subscribers
        self._woke = 0.0
        self._wall = 0.0
        self._done = False
        self._bar = tqdm(
            total=None if settings.loop else len(items),
            unit="msg",
            disable=not settings.progress or None,
            desc=f"replay {settings.rig_id}",
        )

    def declare(self, rt: Runtime) -> None:
        self._rt = rt
        for k, t in {(i.key, i.topic) for i in self._items}:
            self._pubs[k] = rt.publisher(
                k,
                t,
                congestion_control=zenoh.CongestionControl.BLOCK,
                reliability=zenoh.Reliability.RELIABLE,
            )
            self._reach.watch(k, self._pubs[k])
        self._meta = _Meta(self._session, self._s.rig_id, self._log)

    @property
    def finished(self) -> bool:
        return self._done

    def work(self, wait: bool) -> int:
        """Publish what is due, or wait (a tick at least, never past a stop) for the next."""
        assert self._rt is not None and self._meta is not None
        if not self._start:
            waited = self._wait_matching(self._rt)
            if warning := self._reach.start(self._s.rig_id, waited):
                self._say(warning)
            self._meta.announce()
            self._start = self._woke = time.monotonic()
        for change in self._reach.changes():
            self._say(change)
        rate, n = self._s.rate, 0
        while not self._done and not self._rt.stopping and n < BATCH:
            item = self._items[self._next]
            offset = self._passes * self._loop_ns
            if rate is not None:
                due = self._start + (item.log_time_ns + offset - self._t_first) / 1e9 / rate
                now = time.monotonic()
                if due > now:
                    sleep_s = min(max(due, self._woke + PACING_TICK_S) - now, TURN_MAX_S)
                    if n == 0 and not self._rt.wait(sleep_s):
                        self._woke = time.monotonic()
                    return n
            self._pubs[item.key].put(
                _shifted(item.data, offset), attachment=encode_seq(self._seq[item.key])
            )
            if not self._reach.link.connected:
                self._cut_off[item.topic] += 1
            elif not self._reach.matching(item.key):
                self._no_subscriber[item.topic] += 1
            self._seq[item.key] += 1
            self._published[item.topic] += 1
            self._t_last = item.log_time_ns + offset
            self._bar.update()
            n += 1
            self._advance()
        return n

    def _advance(self) -> None:
        self._next += 1
        if self._next == len(self._items):
            self._next = 0
            self._passes += 1
            self._done = not self._s.loop

    def _wait_matching(self, rt: Runtime) -> float:
        """Wait up to ``wait_subscriber_s`` for every publisher to match; how long it did."""
        started = time.monotonic()
        deadline = started + self._s.wait_subscriber_s
        while time.monotonic() < deadline and not self._reach.everyone:
            if rt.wait(0.01):
                break
        return time.monotonic() - started

    def close(self) -> None:
        if self._start:
            self._wall = time.monotonic() - self._start
            for change in self._reach.changes():
                self._say(change)
            self._outages = tuple(self._reach.link.outages())  # the ongoing one ends here
            _finished(self._session, self._s.rig_id, self.report())
        self._bar.close()
        if self._meta is not None:
            self._meta.close()
        self._reach.close()

    def report(self) -> ReplayReport:
        passes = self._passes + (self._next > 0)
        span_s = (self._t_last - self._t_first) / 1e9
        return ReplayReport(
            dict(self._published),
            span_s,
            self._wall,
            passes,
            self._skipped,
            dict(self._cut_off),
            dict(self._no_subscriber),
            self._outages,
        )


def _finished(session: zenoh.Session, rig_id: str, report: ReplayReport) -> None:
    told = f"published {sum(report.published.values())}, {report.loss_text()}"
    fields = health_message(REPLAY_SERVICE, "finished", report.counters(), [told])
    session.put(
        key(rig_id, HEALTH.name, service=REPLAY_SERVICE),
        codec.encode(HEALTH.name, fields),
        encoding=json_encoding(HEALTH.name),
        congestion_control=zenoh.CongestionControl.BLOCK,
        attachment=encode_seq(0),
    )
