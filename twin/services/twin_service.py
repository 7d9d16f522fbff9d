"""``twin run``: the estimator as a long-lived Zenoh service.

Receive threads (Zenoh callbacks) only decode, validate and enqueue; one worker thread runs
the pure filter step and publishes; the smoother runs in a process of its own
(``twin.services.smoother_process``, its drops and restarts counted in health). The queue
is bounded: when full, the oldest message
is dropped and counted. The service holds a liveliness token ``drill/R/alive/twin`` while
running, publishes ``drill/R/twin/bit_state`` for every surface sample,
``drill/R/twin/bit_state_smoothed`` a smoother lag later, and ``drill/R/health/twin``
every second. The model YAML is reloaded on request (SIGHUP) or when the file changes;
the filter keeps its state across a reload when the state layout stays the same.
Sensor settings (noise, downhole clock) come from the ``scenario`` record a replay serves
on ``drill/R/meta/scenario`` when there is one.

Faults. Zenoh clients reconnect to a restarted router by themselves and redeclare their
subscribers, publishers and token; what was sent meanwhile is lost, and the replay's
sequence numbers (attachments) reveal it: ``missed_<topic>``/``gaps_<topic>`` in health
(``replay.sequence.SequenceTracker``). When no surface sample has arrived for
``max(STALE_AFTER_S, STALE_AFTER_PERIODS`` surface intervals) and none waits in the queue,
the estimate is stale: every ``STALE_EVERY_S`` the worker publishes the last estimate
flagged ``stale: true`` with its std growing (``twin.estimate.health.stale_bit_state_fields``)
and health turns degraded and says so; the first fresh sample ends it. Without downhole
samples the filter runs surface-only and goes back to fused when they return
(``FilterConfig.fused_timeout_s``). Every ``bit_state`` carries its own sequence number,
so a consumer counts what it missed; its publisher drops (``CongestionControl.DROP``)
rather than wait for a slow subscriber. A message the decoder refuses is counted by
reason (``rejected_<reason>_<topic>``); an error while stepping is counted (``errors``)
and the service goes on. Under systemd the worker loop sends the watchdog keep-alive
(``twin.services.scaffold.SystemdNotifier``).
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import zenoh

from replay import codec
from replay.scenario import ScenarioRecord
from replay.sequence import SequenceTracker
from replay.topics import (
    BIT_STATE,
    BIT_STATE_SMOOTHED,
    DOWNHOLE,
    HEALTH,
    SURFACE,
    alive_key,
    check_rig_id,
    decode_seq,
    encode_seq,
    key,
    meta_key,
)
from replay.zenoh_io import json_encoding
from twin.errors import EXPECTED_ERRORS
from twin.estimate.estimator import Estimator, Step
from twin.estimate.filter import FilterConfig
from twin.estimate.health import (
    bit_state_fields,
    health_fields,
    smoothed_fields,
    stale_bit_state_fields,
)
from twin.estimate.offline import with_sensor_settings
from twin.estimate.smoother import SmoothedEstimate
from twin.physics.model import Model, load_model
from twin.rig import LumpedChain
from twin.services.scaffold import SystemdNotifier
from twin.services.smoother_process import SmootherProcess

SERVICE = "twin"
HEALTH_PERIOD_S = 1.0
WATCH_PERIOD_S = 0.5
LATENCY_WINDOW = 2000
STALE_AFTER_S = 1.0  # never stale sooner: a loaded host may pause a stream this long
STALE_AFTER_PERIODS = 10  # surface sample intervals without input
STALE_EVERY_S = 0.5
SPREAD_WINDOW = 500  # recent estimates whose spread a stale estimate grows towards
BATCH = 32  # messages the worker takes from the queues at a time


def liveliness_key(rig_id: str, service: str = SERVICE) -> str:
    return alive_key(rig_id, service)


class TwinService:
    """Subscribers, worker thread and publishers around one ``Estimator``."""

    def __init__(
        self,
        session: zenoh.Session,
        rig_id: str,
        chain: LumpedChain,
        model_path: str | Path,
        config: FilterConfig,
        *,
        queue_size: int = 2000,
        say: Callable[[str], None] = print,
        sensors_from_replay: bool = True,
        notifier: SystemdNotifier | None = None,
    ) -> None:
        self.session = session
        self.rig_id = check_rig_id(rig_id)
        self.model_path = Path(model_path)
        self.config = config
        self.say = say
        self._smoother = SmootherProcess()
        self.estimator = self._estimator(chain, load_model(self.model_path), config)
        self._mtime = self._model_mtime()
        # One queue per stream, merged by sample time: Zenoh runs each subscriber's
        # callbacks on its own thread, so across streams the arrival order is not the
        # sample order (seconds apart when a replay runs at full speed).
        self._queues: dict[str, deque[tuple[codec.Message, float]]] = {
            t: deque(maxlen=queue_size) for t in (SURFACE.name, DOWNHOLE.name)
        }
        self._cond = threading.Condition()
        self._lock = threading.Lock()
        self._decoders = {t: codec.Decoder() for t in (SURFACE.name, DOWNHOLE.name)}
        self.counters: Counter[str] = Counter()
        self.reload_requested = threading.Event()
        self._stop = threading.Event()
        self._latency_s: deque[float] = deque(maxlen=LATENCY_WINDOW)
        self._sensors_pending = sensors_from_replay
        self._started = time.monotonic()
        self._worker = threading.Thread(target=self._work, name="twin-worker", daemon=True)
        self._subs: list[zenoh.Subscriber] = []
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._token: zenoh.LivelinessToken | None = None
        self._note = ""
        self.notifier = notifier or SystemdNotifier.from_env()
        self._seq = SequenceTracker()
        self._out_seq: Counter[str] = Counter()
        self._last_surface = time.monotonic()  # receipt of the last accepted surface sample
        self._stale_since: float | None = None
        self._next_stale = 0.0
        self._lag_s = 0.0
        self._recent: deque[tuple[float, float]] = deque(maxlen=SPREAD_WINDOW)

    def _estimator(self, chain: LumpedChain, model: Model, config: FilterConfig) -> Estimator:
        return Estimator(chain, model, config, smoother=self._smoother.new_chain)

    # ------------------------------------------------------------ lifecycle

    def start(self, worker: bool = True) -> None:
        """Declare publishers, subscribers and the token; ``worker=False`` leaves the
        processing to ``process_pending`` calls (tests driving the service step by step)."""
        self._smoother.start(self.estimator.filter.n)
        for t in (BIT_STATE, BIT_STATE_SMOOTHED):
            self._pubs[t.name] = self.session.declare_publisher(
                key(self.rig_id, t.name),
                encoding=json_encoding(t.schema_name),
                congestion_control=zenoh.CongestionControl.DROP,
            )
        self._pubs[HEALTH.name] = self.session.declare_publisher(
            key(self.rig_id, HEALTH.name, service=SERVICE), encoding=json_encoding(HEALTH.name)
        )
        if worker:
            self._worker.start()
        streams = (SURFACE.name, DOWNHOLE.name) if self.config.use_downhole else (SURFACE.name,)
        for topic in streams:
            self._subs.append(
                self.session.declare_subscriber(key(self.rig_id, topic), self._callback(topic))
            )
        self._token = self.session.liveliness().declare_token(liveliness_key(self.rig_id))
        self.notifier.ready(f"twin for rig {self.rig_id}")

    def stop(self) -> None:
        self.notifier.stopping()
        for s in self._subs:
            s.undeclare()
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._worker.is_alive():
            self._worker.join(timeout=10)
        self._publish_health(final=True)
        self._smoother.close()
        if self._token is not None:
            self._token.undeclare()
        for p in self._pubs.values():
            p.undeclare()

    # ------------------------------------------------------------ receive side

    def _callback(self, topic: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            att = sample.attachment
            self.receive(topic, sample.payload.to_bytes(), None if att is None else att.to_bytes())

        return on_sample

    def receive(self, topic: str, payload: bytes, attachment: bytes | None = None) -> None:
        """One input sample: count its sequence number, decode and validate, enqueue."""
        self._seq.see(topic, decode_seq(attachment))
        with self._lock:
            msg = self._decoders[topic].decode(topic, payload)
        if isinstance(msg, codec.Reject):
            return
        now = time.monotonic()
        with self._cond:
            if topic == SURFACE.name:
                self._last_surface = now
            q = self._queues[topic]
            if len(q) == q.maxlen:
                self.counters["dropped_queue_full"] += 1
            q.append((msg, now))
            self._cond.notify()

    def _queued(self) -> int:
        return sum(len(q) for q in self._queues.values())

    def _pop(self, limit: int) -> list[tuple[codec.Message, float]]:
        """Up to ``limit`` queued messages, earliest time stamp first, the order of a log
        (the filter's reorder window takes up the downhole clock's offset, as offline);
        the caller holds ``_cond``."""
        out = []
        surface, downhole = self._queues[SURFACE.name], self._queues[DOWNHOLE.name]
        while len(out) < limit and (surface or downhole):
            take_surface = not downhole or (surface and surface[0][0].t_ns <= downhole[0][0].t_ns)
            out.append((surface if take_surface else downhole).popleft())
        return out

    def process_pending(self) -> int:
        """Process what is queued, in the calling thread; how many messages."""
        n = 0
        while True:
            with self._cond:
                batch = self._pop(BATCH)
            if not batch:
                self._publish_smoothed(self._smoother.collect())
                return n
            self._process_batch(batch)
            n += len(batch)

    def _process_batch(self, batch: list[tuple[codec.Message, float]]) -> None:
        for msg, received in batch:
            self._lag_s = time.monotonic() - received
            self._process(msg)

    # ------------------------------------------------------------ worker

    def _work(self) -> None:
        next_health = time.monotonic()
        next_watch = time.monotonic()
        while not self._stop.is_set():
            with self._cond:
                if not self._queued():
                    self._cond.wait(timeout=0.1)
                batch = self._pop(BATCH)
            self._process_batch(batch)
            # housekeeping once a batch: a backlog is worked off in batches of BATCH
            now = time.monotonic()
            self.notifier.watchdog()
            if now >= next_watch:
                next_watch = now + WATCH_PERIOD_S
                self._maybe_reload()
            self._maybe_stale(now)
            self._publish_smoothed(self._smoother.collect())
            if now >= next_health:
                next_health = now + HEALTH_PERIOD_S
                self._publish_health()

    def _process(self, msg: codec.Message) -> None:
        if self._sensors_pending:
            self._sensors_pending = False
            self._sensors_from_replay()
        if msg.topic == SURFACE.name and self._stale_since is not None:
            stale_s = time.monotonic() - self._stale_since
            self.say(f"twin run: surface input back after {stale_s:.1f} s stale")
            self._stale_since = None
            self._note = ""
        t0 = time.perf_counter()
        try:
            step = self.estimator.push(msg)
            self._publish(step)
        except Exception as err:
            # the service outlives any input: count it, say why, keep the last good state
            self.counters["errors"] += 1
            self._note = f"error on a {msg.topic} message at t_ns {msg.t_ns}: {err}"
            return
        self._latency_s.append(time.perf_counter() - t0)
        self.counters["processed"] += 1

    def _put(self, topic: str, fields: dict[str, object]) -> None:
        """Publish an estimate with its sequence number; a non-finite one is counted, not sent."""
        try:
            payload = codec.dumps(fields)
        except ValueError:  # JSON has no NaN or infinity
            self.counters[f"non_finite_{topic}"] += 1
            return
        self._pubs[topic].put(payload, attachment=encode_seq(self._out_seq[topic]))
        self._out_seq[topic] += 1
        self.counters[f"published_{topic}"] += 1

    def _publish(self, step: Step) -> None:
        name = self.estimator.model.name
        for e in step.estimates:
            self._put(BIT_STATE.name, bit_state_fields(e, name))
            self._recent.append((e.bit_rpm, e.tob_nm))
        self._publish_smoothed(step.smoothed)
        for ev in step.events:
            if ev.startswith("reinit"):
                self._note = ev
                self.say(f"twin run: {ev}")

    def _publish_smoothed(self, smoothed: Iterable[SmoothedEstimate]) -> None:
        name = self.estimator.model.name
        for s in smoothed:
            self._put(BIT_STATE_SMOOTHED.name, smoothed_fields(s, name))

    def _maybe_stale(self, now: float) -> None:
        """Publish the last estimate flagged stale while no surface input arrives."""
        last = self.estimator.last
        if last is None:
            return
        with self._cond:
            if self._queued():  # still working through what arrived: late, not stale
                return
            age = now - self._last_surface
        interval = self.estimator.state.surface_interval_s or 0.0
        if age < max(STALE_AFTER_S, STALE_AFTER_PERIODS * interval) or now < self._next_stale:
            return
        if self._stale_since is None:
            self._stale_since = now - age
            self.counters["stale_episodes"] += 1
            self._note = "no surface input: the estimate is stale"
            self.say(f"twin run: no surface input for {age:.1f} s: publishing stale estimates")
        self._next_stale = now + STALE_EVERY_S
        recent = np.array(self._recent) if self._recent else np.zeros((1, 2))
        travel = self.estimator.filter.travel_s
        fields = stale_bit_state_fields(
            last,
            self.estimator.model.name,
            age,
            float(np.std(recent[:, 0])),
            float(np.std(recent[:, 1])),
            travel if math.isfinite(travel) else 1.0,
        )
        self._put(BIT_STATE.name, fields)
        self.counters[f"stale_{BIT_STATE.name}"] += 1

    def _sensors_from_replay(self) -> None:
        try:
            replies = list(self.session.get(meta_key(self.rig_id, "scenario"), timeout=1.0))
        except zenoh.ZError:
            return
        for r in replies:
            if r.ok is None:
                continue
            try:
                record = ScenarioRecord.parse(
                    json.loads(r.ok.payload.to_bytes()), str(r.ok.key_expr)
                )
            except (ValueError, *EXPECTED_ERRORS):
                continue
            if record.settings is None:
                continue
            cfg = with_sensor_settings(self.config, record.settings)
            self.config = cfg
            self.estimator = self._estimator(self.estimator.chain, self.estimator.model, cfg)
            self.say("twin run: sensor settings from the replay's scenario record")
            return

    def _model_mtime(self) -> float:
        try:
            return self.model_path.stat().st_mtime
        except OSError:
            return 0.0

    def _maybe_reload(self) -> None:
        mtime = self._model_mtime()
        if not (self.reload_requested.is_set() or mtime != self._mtime):
            return
        self.reload_requested.clear()
        self._mtime = mtime
        try:
            model = load_model(self.model_path)
        except EXPECTED_ERRORS as err:
            self.counters["model_reload_errors"] += 1
            self._note = f"model reload failed, keeping {self.estimator.model.name}: {err}"
            self.say(f"twin run: {self._note}")
            return
        kept = self.estimator.reload(model)
        self._note = ""
        self.say(
            f"twin run: reloaded model {model.name} (effects: "
            f"{', '.join(model.effect_names()) or 'none'}; state {'kept' if kept else 'reset'})"
        )

    # ------------------------------------------------------------ health

    def latency_percentile_s(self, q: float) -> float:
        lat = list(self._latency_s)
        return float(np.percentile(lat, q)) if lat else 0.0

    def _publish_health(self, final: bool = False) -> None:
        fields = self.health()
        if final:
            fields["status"] = "finished"
        pub = self._pubs.get(HEALTH.name)
        if pub is not None:
            pub.put(codec.encode(HEALTH.name, fields))

    def health(self) -> dict[str, object]:
        """The health message now: status, counters, lag and input age."""
        with self._lock:
            decoder_counts = {}
            for d in self._decoders.values():
                decoder_counts.update(d.counts())
        est = self.estimator
        counters = Counter(self.counters)
        counters.update(est.counters)
        counters.update(self._seq.counts())
        counters["notify_errors"] = self.notifier.errors
        counters["smoother_dropped"] = self._smoother.dropped
        counters["smoother_restarts"] = self._smoother.restarts
        counters["smoother_lost"] = self._smoother.lost
        counters["queue_len"] = self._queued()
        counters["processing_p99_us"] = int(self.latency_percentile_s(99) * 1e6)
        return health_fields(
            SERVICE,
            None,
            counters,
            decoder_counts,
            est.filter.resolves(est.state),
            est.filter.travel_s,
            est.state.surface_interval_s,
            uptime_s=time.monotonic() - self._started,
            lag_s=self._lag_s,
            input_age_s=time.monotonic() - self._last_surface,
            extra=self._note,
        )
