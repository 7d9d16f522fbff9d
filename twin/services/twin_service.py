"""``twin run``: the estimator as a long-lived Zenoh service.

Receive threads (Zenoh callbacks) only decode, validate and enqueue; one worker thread runs
the pure filter step and publishes. The queue is bounded: when full, the oldest message
is dropped and counted. The service holds a liveliness token ``drill/R/alive/twin`` while
running, publishes ``drill/R/twin/bit_state`` for every surface sample,
``drill/R/twin/bit_state_smoothed`` a smoother lag later, and ``drill/R/health/twin``
every second. The model YAML is reloaded on request (SIGHUP) or when the file changes;
the filter keeps its state across a reload when the state layout stays the same.
Sensor settings (noise, downhole clock) come from the ``scenario`` record a replay serves
on ``drill/R/meta/scenario`` when there is one.
"""

from __future__ import annotations

import json
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import zenoh

from replay import codec
from replay.topics import (
    BIT_STATE,
    BIT_STATE_SMOOTHED,
    DOWNHOLE,
    HEALTH,
    KEY_ROOT,
    SURFACE,
    check_rig_id,
    key,
    meta_key,
)
from replay.zenoh_io import json_encoding
from twin.errors import TwinError
from twin.estimate.estimator import Estimator, Step
from twin.estimate.filter import FilterConfig
from twin.estimate.health import bit_state_fields, health_fields, smoothed_fields
from twin.estimate.offline import sensor_settings
from twin.physics.model import load_model
from twin.rig import LumpedChain

SERVICE = "twin"
HEALTH_PERIOD_S = 1.0
WATCH_PERIOD_S = 0.5
LATENCY_WINDOW = 2000


def liveliness_key(rig_id: str, service: str = SERVICE) -> str:
    return f"{KEY_ROOT}/{check_rig_id(rig_id)}/alive/{check_rig_id(service)}"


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
    ) -> None:
        self.session = session
        self.rig_id = check_rig_id(rig_id)
        self.model_path = Path(model_path)
        self.config = config
        self.say = say
        self.estimator = Estimator(chain, load_model(self.model_path), config)
        self._mtime = self._model_mtime()
        self._queue: deque[codec.Message] = deque(maxlen=queue_size)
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

    # ------------------------------------------------------------ lifecycle

    def start(self) -> None:
        for t in (BIT_STATE, BIT_STATE_SMOOTHED):
            self._pubs[t.name] = self.session.declare_publisher(
                key(self.rig_id, t.name), encoding=json_encoding(t.schema_name)
            )
        self._pubs[HEALTH.name] = self.session.declare_publisher(
            key(self.rig_id, HEALTH.name, service=SERVICE), encoding=json_encoding(HEALTH.name)
        )
        self._worker.start()
        for topic in (SURFACE.name, DOWNHOLE.name):
            self._subs.append(
                self.session.declare_subscriber(key(self.rig_id, topic), self._callback(topic))
            )
        self._token = self.session.liveliness().declare_token(liveliness_key(self.rig_id))

    def stop(self) -> None:
        for s in self._subs:
            s.undeclare()
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        self._worker.join(timeout=10)
        self._publish_health(final=True)
        if self._token is not None:
            self._token.undeclare()
        for p in self._pubs.values():
            p.undeclare()

    # ------------------------------------------------------------ receive side

    def _callback(self, topic: str) -> Callable[[zenoh.Sample], None]:
        decoder = self._decoders[topic]

        def on_sample(sample: zenoh.Sample) -> None:
            with self._lock:
                msg = decoder.decode(topic, sample.payload.to_bytes())
            if isinstance(msg, codec.Reject):
                return
            with self._cond:
                if len(self._queue) == self._queue.maxlen:
                    self.counters["dropped_queue_full"] += 1
                self._queue.append(msg)
                self._cond.notify()

        return on_sample

    # ------------------------------------------------------------ worker

    def _work(self) -> None:
        next_health = time.monotonic()
        next_watch = time.monotonic()
        while not self._stop.is_set():
            with self._cond:
                if not self._queue:
                    self._cond.wait(timeout=0.1)
                msg = self._queue.popleft() if self._queue else None
            now = time.monotonic()
            if now >= next_watch:
                next_watch = now + WATCH_PERIOD_S
                self._maybe_reload()
            if msg is not None:
                self._process(msg)
            if time.monotonic() >= next_health:
                next_health = time.monotonic() + HEALTH_PERIOD_S
                self._publish_health()

    def _process(self, msg: codec.Message) -> None:
        if self._sensors_pending:
            self._sensors_pending = False
            self._sensors_from_replay()
        t0 = time.perf_counter()
        try:
            step = self.estimator.push(msg)
        except TwinError as err:
            self.counters["errors"] += 1
            self._note = str(err)
            return
        self._publish(step)
        self._latency_s.append(time.perf_counter() - t0)
        self.counters["processed"] += 1

    def _publish(self, step: Step) -> None:
        name = self.estimator.model.name
        for e in step.estimates:
            self._pubs[BIT_STATE.name].put(codec.dumps(bit_state_fields(e, name)))
            self.counters[f"published_{BIT_STATE.name}"] += 1
        for s in step.smoothed:
            self._pubs[BIT_STATE_SMOOTHED.name].put(codec.dumps(smoothed_fields(s, name)))
            self.counters[f"published_{BIT_STATE_SMOOTHED.name}"] += 1
        for ev in step.events:
            if ev.startswith("reinit"):
                self._note = ev
                self.say(f"twin run: {ev}")

    def _sensors_from_replay(self) -> None:
        try:
            replies = list(self.session.get(meta_key(self.rig_id, "scenario"), timeout=1.0))
        except zenoh.ZError:
            return
        for r in replies:
            if r.ok is None:
                continue
            try:
                record = json.loads(r.ok.payload.to_bytes())
                found = sensor_settings(record["settings"])
            except (ValueError, KeyError, TypeError, TwinError):
                continue
            cfg = replace(
                self.config,
                noise={**found["noise"], **self.config.noise},
                downhole_clock_offset_s=self.config.downhole_clock_offset_s
                or found["downhole_clock_offset_s"],
                downhole_clock_drift_ppm=self.config.downhole_clock_drift_ppm
                or found["downhole_clock_drift_ppm"],
            )
            self.config = cfg
            self.estimator = Estimator(self.estimator.chain, self.estimator.model, cfg)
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
        except TwinError as err:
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
        with self._lock:
            decoder_counts = {}
            for d in self._decoders.values():
                decoder_counts.update(d.counts())
        est = self.estimator
        counters = Counter(self.counters)
        counters.update(est.counters)
        counters["queue_len"] = len(self._queue)
        counters["processing_p99_us"] = int(self.latency_percentile_s(99) * 1e6)
        fields = health_fields(
            SERVICE,
            None,
            counters,
            decoder_counts,
            est.filter.resolves(est.state),
            est.filter.travel_s,
            est.state.surface_interval_s,
            uptime_s=time.monotonic() - self._started,
            extra=self._note,
        )
        if final:
            fields["status"] = "finished"
        pub = self._pubs.get(HEALTH.name)
        if pub is not None:
            pub.put(codec.encode(HEALTH.name, fields))
