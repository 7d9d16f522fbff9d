"""``twin alerts --rig-id R``: the alert node as a long-lived Zenoh service.

Subscribes to ``drill/R/twin/bit_state``, ``drill/R/surface`` and ``drill/R/downhole``;
the Zenoh callbacks only enqueue the raw payloads (bounded queue, the oldest sample dropped
when full), one worker thread decodes (``replay.codec.Decoder``, rejects counted), steps the
node and publishes every alert on ``drill/R/alerts``. A liveliness token
``drill/R/alive/alerts`` lives while the service runs, and ``drill/R/health/alerts``
reports the counters every ``health_every_s``. No input stops the service: a message the
decoder refuses is counted by reason (``rejected_<reason>_<topic>``), an error in a step
is counted and reported, and the service goes on. A stale ``bit_state`` (the twin saying it
has no input, ``stale: true``) is counted (``stale_bit_state``) and not stepped: it carries
no new information about the bit. Sequence numbers of the inputs (attachments) reveal
samples lost on the way (``missed_<topic>``, ``replay.sequence.SequenceTracker``), a
router restart for instance, after which the Zenoh client reconnects by itself. Under
systemd the worker loop sends the watchdog keep-alive. The worker takes a batch of samples
at a time (``replay.inbox``), so a backlog never holds off the keep-alive, the health or a stop; on
a stop it works off what is queued for at most ``STOP_DRAIN_S`` and counts what is left
(``unprocessed_at_stop``).
"""

from __future__ import annotations

import json
import sys
import threading
import time
import traceback
from collections import Counter
from collections.abc import Callable, Sequence

import zenoh

from replay import codec
from replay.inbox import Inbox
from replay.sequence import SequenceTracker
from replay.topics import ALERT, BIT_STATE, DOWNHOLE, HEALTH, SURFACE, decode_seq, key, meta_key
from replay.zenoh_io import json_encoding, open_service_session, stop_on_signals
from twin.alerts.node import NodeConfig, NodeState, step
from twin.errors import EXPECTED_ERRORS
from twin.rig import parse_rig
from twin.services.scaffold import SystemdNotifier
from twin.services.twin_service import liveliness_key

SERVICE = "alerts"
INPUTS = (BIT_STATE.name, SURFACE.name, DOWNHOLE.name)
QUEUE_SIZE = 100_000
HEALTH_EVERY_S = 1.0
STOP_DRAIN_S = 5.0


class AlertService:
    def __init__(
        self,
        session: zenoh.Session,
        rig_id: str,
        config: NodeConfig,
        say: Callable[[str], None] = print,
        queue_size: int = QUEUE_SIZE,
        notifier: SystemdNotifier | None = None,
        stop_drain_s: float = STOP_DRAIN_S,
    ) -> None:
        self._session = session
        self._rig = rig_id
        self._state = NodeState(config=config)
        self._say = say
        self._inbox: Inbox[tuple[str, bytes, float]] = Inbox(maxlen=queue_size)
        self._counters: Counter[str] = Counter()
        self._decoder = codec.Decoder()
        self._started = time.monotonic()
        self._notifier = notifier or SystemdNotifier.from_env()
        self._seq = SequenceTracker()
        self._lag_s = 0.0
        self._stop_drain_s = stop_drain_s

    @property
    def state(self) -> NodeState:
        return self._state

    def _callback(self, topic: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            att = sample.attachment
            self.enqueue(topic, sample.payload.to_bytes(), None if att is None else att.to_bytes())

        return on_sample

    def enqueue(self, topic: str, payload: bytes, attachment: bytes | None = None) -> None:
        """A received sample (all a Zenoh callback does): sequence number counted, payload
        queued for the worker (the oldest dropped and counted when the queue is full)."""
        self._seq.see(topic, decode_seq(attachment))
        self._inbox.put((topic, payload, time.monotonic()))

    def run(self, stop: threading.Event) -> dict[str, int]:
        s = self._session
        subs = [s.declare_subscriber(key(self._rig, t), self._callback(t)) for t in INPUTS]
        pub = s.declare_publisher(
            key(self._rig, ALERT.name),
            encoding=json_encoding(ALERT.schema_name),
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        health = s.declare_publisher(
            key(self._rig, HEALTH.name, SERVICE), encoding=json_encoding(HEALTH.schema_name)
        )
        token = s.liveliness().declare_token(liveliness_key(self._rig, SERVICE))
        self._say(f"alerts service ready: drill/{self._rig}/alerts")
        self._notifier.ready(f"alerts for rig {self._rig}")
        next_health = time.monotonic()
        try:
            while not stop.is_set():
                self._notifier.watchdog()
                for topic, payload, received in self._inbox.take():
                    self._lag_s = time.monotonic() - received
                    self.handle(topic, payload, pub)
                if time.monotonic() >= next_health:
                    health.put(codec.encode(HEALTH.name, self.health("ok")))
                    next_health = time.monotonic() + HEALTH_EVERY_S
            self._notifier.stopping()
            deadline = time.monotonic() + self._stop_drain_s
            while time.monotonic() < deadline and (items := self._inbox.take(wait=False)):
                for topic, payload, _ in items:
                    self.handle(topic, payload, pub)
            if self._inbox:
                self._counters["unprocessed_at_stop"] = len(self._inbox)
                self._say(f"stopped with {len(self._inbox)} samples not worked off")
            health.put(codec.encode(HEALTH.name, self.health("finished")))
        finally:
            token.undeclare()
            for sub in subs:
                sub.undeclare()
            pub.undeclare()
            health.undeclare()
        return self._totals()

    def handle(self, topic: str, payload: bytes, pub: zenoh.Publisher) -> None:
        """One input sample, in the worker: decode, step the node, publish its alerts."""
        self._counters["received"] += 1
        if topic == BIT_STATE.name and _is_stale(payload):
            self._counters[f"stale_{topic}"] += 1
            return
        msg = self._decoder.decode(topic, payload)
        if isinstance(msg, codec.Reject):
            self._counters[f"rejected_{msg.reason}"] += 1
            self._counters[f"rejected_{msg.reason}_{topic}"] += 1
            return
        try:
            self._state, alerts = step(self._state, msg)
        except Exception:  # the service outlives any input: count it, say it, go on
            self._counters["errors"] += 1
            self._say(f"error on a {topic} message:\n{traceback.format_exc()}")
            return
        for alert in alerts:
            pub.put(codec.encode(ALERT.name, alert))
            self._counters[f"published_{ALERT.name}"] += 1
            self._say(f"{alert['state']} {alert['kind']}: {alert['message']}")

    def _totals(self) -> dict[str, int]:
        """The service's own counters with the inputs the full queue dropped."""
        dropped = self._inbox.dropped
        return {**self._counters, **({"dropped": dropped} if dropped else {})}

    def health(self, status: str) -> dict[str, object]:
        """The health message now (``ok`` turns ``degraded`` after an error)."""
        if status == "ok" and self._counters["errors"]:
            status = "degraded"
        counters = {**self._totals(), **self._seq.counts()}
        counters["notify_errors"] = self._notifier.errors
        counters["queue_len"] = len(self._inbox)
        return {
            "t_ns": time.time_ns(),
            "service": SERVICE,
            "status": status,
            "counters": counters,
            "uptime_s": time.monotonic() - self._started,
            "lag_s": max(self._lag_s, 0.0),
        }


def _is_stale(payload: bytes) -> bool:
    """A valid bit_state that says it is stale (validated without the stream's time checks,
    so its advanced time stamp does not make the next fresh estimate look backwards)."""
    if b'"stale"' not in payload:  # the common case, without parsing twice
        return False
    msg = codec.parse(BIT_STATE.name, payload)
    return isinstance(msg, codec.Message) and msg.get("stale") is True


def rig_radius(session: zenoh.Session, rig_id: str, timeout_s: float = 1.0) -> float | None:
    """Bit radius from the rig description served on ``drill/R/meta/rig``, if any."""
    try:
        replies = list(session.get(meta_key(rig_id, "rig"), timeout=timeout_s))
    except zenoh.ZError:
        return None
    for reply in replies:
        if reply.ok is None:
            continue
        try:
            text = json.loads(reply.ok.payload.to_bytes())["text"]
            return parse_rig(text, f"{meta_key(rig_id, 'rig')}").bit_radius_m
        except (ValueError, KeyError, TypeError, *EXPECTED_ERRORS):
            continue
    return None


def serve(
    rig_id: str,
    connect: Sequence[str] | None,
    config_file: str | None,
    make_config: Callable[[float | None], NodeConfig],
) -> int:
    """Run the service until SIGTERM/SIGINT; ``make_config`` gets the served bit radius."""
    say = lambda text: print(text, flush=True)  # noqa: E731
    session, how = open_service_session(connect, config_file)
    try:
        say(how)
        config = make_config(rig_radius(session, rig_id))
        if config.bit_radius_m is None:
            say("no rig description (--rig or drill/R/meta/rig): mu reported as TOB/WOB")
        with stop_on_signals() as stop:
            counters = AlertService(session, rig_id, config, say).run(stop)
        say("alerts service stopped: " + json.dumps(counters, sort_keys=True))
    finally:
        session.close()
    sys.stdout.flush()
    return 0
