"""Recording of a rig's Zenoh traffic (``drill/<rig-id>/**``) to MCAP files.

Each sample is written as received, with its topic's schema, ``log_time`` = its ``t_ns``
(the receive time when the payload is not a valid message; such samples are counted),
``publish_time`` = receive time and ``sequence`` = the replay's sequence number. Loss is
bounded on a crash: a chunk is closed once it spans ``max_chunk_s`` of data or has been
open that long, and closed chunks go to the operating system at once, so a SIGKILL loses at
most the open chunk and leaves a file ``replay.mcaplog.read_log`` recovers. SIGTERM/SIGINT
close the file cleanly. A new file starts every ``rotate_s`` of recording (wall) time.
The rig's metadata records (``drill/<rig-id>/meta/*``) arrive announced ahead of a replay's
data, and are asked for whenever a file opens (a recorder that joins late, a rotated file);
either way they go through the receive queue and into the open file when they arrive.
Sequence numbers (``replay.sequence``, per key) reveal lost samples; the replay's final
health message (``replay.player``) also reveals a lost tail. The recorder runs on
``replay.service``: while it runs it holds the liveliness token
``drill/<rig-id>/alive/recorder`` and publishes its counts on ``drill/<rig-id>/health/recorder``
every ``health_every_s`` (received, lost and invalid per topic, files; not recorded itself, so
a file opens with the first sample from the rig); at a stop it writes everything queued.
"""

from __future__ import annotations

import json
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import zenoh

from replay import LogError, ReplayError, codec
from replay.inbox import Inbox
from replay.mcaplog import LogWriter
from replay.player import REPLAY_SERVICE
from replay.sequence import SequenceTracker
from replay.service import Runtime, ServiceSettings, Worker
from replay.topics import HEALTH, decode_seq, key, meta_key, rig_keys, topic_of_key

RECORDER_SERVICE = "recorder"


@dataclass(frozen=True)
class RecordSettings:
    rig_id: str
    out_dir: Path
    rotate_s: float = 600.0
    max_chunk_s: float = 1.0
    meta_timeout_s: float = 30.0
    health_every_s: float = 1.0

    def __post_init__(self) -> None:
        if not self.rotate_s > 0:
            raise ReplayError(f"--rotate-s must be > 0, got {self.rotate_s!r}")


@dataclass(frozen=True)
class RecordReport:
    files: tuple[str, ...]
    received: dict[str, int]
    lost: dict[str, int]  # sequence gaps + missed start + lost tail, per topic
    invalid: dict[str, dict[str, int]]
    duplicates: int = 0
    unsequenced: int = 0
    foreign: int = 0
    details: dict[str, int] = field(default_factory=dict)

    def text(self) -> str:
        total = sum(self.received.values())
        counts = ", ".join(f"{t} {n}" for t, n in sorted(self.received.items())) or "none"
        lost = sum(self.lost.values())
        lines = [
            f"recorded {total} messages ({counts}) in {len(self.files)} file(s)",
            *(f"  {f}" for f in self.files),
            f"lost {lost} ("
            + ", ".join(f"{k} {v}" for k, v in sorted(self.details.items()))
            + ")"
            + (
                f": {', '.join(f'{t} {n}' for t, n in sorted(self.lost.items()) if n)}"
                if lost
                else ""
            ),
        ]
        bad = sum(sum(r.values()) for r in self.invalid.values())
        if bad:
            lines.append(f"invalid payloads recorded as received: {bad}: {self.invalid}")
        if self.duplicates or self.unsequenced or self.foreign:
            lines.append(
                f"duplicates {self.duplicates}, without sequence number {self.unsequenced}, "
                f"outside the contract {self.foreign}"
            )
        return "\n".join(lines)


@dataclass(frozen=True)
class _Sample:
    key: str
    payload: bytes
    attachment: bytes | None
    recv_ns: int


@dataclass(frozen=True)
class _MetaReply:
    name: str
    record: dict[str, str]


class Recorder(Worker):
    """Subscribes to a rig's keys and writes what arrives; ``run`` until ``stop`` is set."""

    def __init__(
        self, session: zenoh.Session, settings: RecordSettings, say: Callable[[str], None] = print
    ) -> None:
        self._session = session
        self._s = settings
        self._say = say
        self._inbox: Inbox[_Sample | _MetaReply] = Inbox()  # unbounded: everything is written
        self._writer: LogWriter | None = None
        self._file_metadata: dict[str, dict[str, str]] = {}
        self._meta_prefix = meta_key(settings.rig_id, "")
        self._own_health = key(settings.rig_id, HEALTH.name, RECORDER_SERVICE)
        self._file_opened_ns = 0
        self._files: list[str] = []
        self._last_metadata: dict[str, dict[str, str]] = {}
        self._received: Counter[str] = Counter()
        self._invalid: dict[str, Counter[str]] = {}
        self._seq = SequenceTracker()  # per key
        self._tail_lost: Counter[str] = Counter()
        self._foreign = 0
        try:
            settings.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise LogError(f"{settings.out_dir}: cannot create: {err.strerror}") from err

    def _on_sample(self, sample: zenoh.Sample) -> None:
        if str(sample.key_expr) == self._own_health:
            return
        if str(sample.key_expr).startswith(self._meta_prefix):
            self._queue_metadata(sample)
            return
        att = sample.attachment
        self._inbox.put(
            _Sample(
                str(sample.key_expr),
                sample.payload.to_bytes(),
                None if att is None else att.to_bytes(),
                time.time_ns(),
            )
        )

    def run(self, stop: threading.Event, ready: Callable[[], None] | None = None) -> RecordReport:
        """Record until ``stop`` is set; ``ready`` is called once the recorder listens."""
        settings = ServiceSettings(
            self._s.rig_id,
            RECORDER_SERVICE,
            health_every_s=self._s.health_every_s,
            stop_drain_s=None,  # everything received is written
            ready_status=f"recording {rig_keys(self._s.rig_id)}",
        )
        Runtime(self._session, settings, self, say=self._say).run(stop, ready)
        return self._report()

    def declare(self, rt: Runtime) -> None:
        rt.subscriber(rig_keys(self._s.rig_id), self._on_sample)

    def work(self, wait: bool) -> int:
        items = self._inbox.take(wait)
        for item in items:
            self._dispatch(item)
        if self._writer is not None:
            self._writer.flush_idle(self._s.max_chunk_s)
        return len(items)

    def pending(self) -> int:
        return len(self._inbox)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()

    def health(self, status: str) -> dict[str, object]:
        r = self._report()
        counters = {f"received_{t}": n for t, n in r.received.items()}
        counters |= {f"lost_{t}": n for t, n in r.lost.items() if n}
        for t, reasons in r.invalid.items():
            counters |= {f"invalid_{reason}_{t}": n for reason, n in reasons.items()}
        counters |= {"files": len(r.files), "duplicates": r.duplicates, "foreign": r.foreign}
        lost = sum(r.lost.values())
        fields: dict[str, object] = {
            "t_ns": time.time_ns(),
            "service": RECORDER_SERVICE,
            "status": "degraded" if status == "ok" and lost else status,
            "counters": counters,
        }
        if lost:
            fields["message"] = f"{lost} samples lost on the way (sequence numbers)"
        return fields

    def _dispatch(self, item: _Sample | _MetaReply) -> None:
        if isinstance(item, _Sample):
            self._handle(item)
        else:
            self._last_metadata[item.name] = item.record
            self._write_metadata()
            self._say(f"metadata record {item.name!r} received")

    def _handle(self, s: _Sample) -> None:
        t = topic_of_key(self._s.rig_id, s.key)
        if t is None:
            self._foreign += 1
            return
        parsed = codec.parse(t.name, s.payload)
        if isinstance(parsed, codec.Message):
            log_time = parsed.t_ns
        else:
            log_time = s.recv_ns
            self._invalid.setdefault(t.name, Counter())[parsed.reason] += 1
        seq = decode_seq(s.attachment)
        self._seq.see(s.key, seq)
        writer = self._writer_for(s.recv_ns)
        writer.write(t.name, log_time, s.payload, publish_time_ns=s.recv_ns, sequence=seq or 0)
        self._received[t.name] += 1
        if (
            t.name == HEALTH.name
            and isinstance(parsed, codec.Message)
            and parsed["service"] == REPLAY_SERVICE
            and parsed["status"] == "finished"
        ):
            self._check_tail(parsed)

    def _check_tail(self, finished: codec.Message) -> None:
        """Samples the replay says it sent beyond the last sequence number received."""
        last: dict[str, int | None] = {}
        for k in self._seq.streams():
            t = topic_of_key(self._s.rig_id, k)
            if t is not None and not t.per_service:
                last[t.name] = self._seq.last(k)
        for name, n in finished.get("counters", {}).items():
            if not name.startswith("published_"):
                continue  # what the replay counts besides what it sent
            topic_name = name.removeprefix("published_")
            seen = last.get(topic_name)
            self._tail_lost[topic_name] += max(0, n - (0 if seen is None else seen + 1))

    def _writer_for(self, recv_ns: int) -> LogWriter:
        """The open file, or a new one when none is open or it is ``rotate_s`` old."""
        w = self._writer
        if w is not None and recv_ns - self._file_opened_ns < self._s.rotate_s * 1e9:
            return w
        if w is not None:
            w.close()
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        path = self._s.out_dir / f"{self._s.rig_id}_{stamp}_{len(self._files):03d}.mcap"
        self._writer = w = LogWriter(path, max_chunk_s=self._s.max_chunk_s)
        self._file_opened_ns = recv_ns
        self._files.append(str(path))
        self._file_metadata = {}
        # A rotated file keeps the last records until fresher replies arrive.
        self._write_metadata()
        w.flush()  # the header on disk at once: a file killed now is still readable
        self._ask_metadata()
        self._say(f"writing {path}")
        return w

    def _write_metadata(self) -> None:
        """Write into the open file each known record it does not hold in that version."""
        w = self._writer
        if w is None:
            return
        new = {n: r for n, r in self._last_metadata.items() if self._file_metadata.get(n) != r}
        for name, record in new.items():
            w.add_metadata(name, record)
        if new:
            self._file_metadata.update(new)
            w.flush()  # rare and small: to the operating system at once, like closed chunks

    def _ask_metadata(self) -> None:
        """Query the rig's metadata records; replies are queued (see ``_on_meta_reply``)."""
        self._session.get(
            meta_key(self._s.rig_id),
            self._on_meta_reply,
            timeout=self._s.meta_timeout_s,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
        )

    def _on_meta_reply(self, reply: zenoh.Reply) -> None:
        if reply.ok is not None:
            self._queue_metadata(reply.ok)

    def _queue_metadata(self, sample: zenoh.Sample) -> None:
        """Queue a metadata record (a JSON object); anything else there is not a record."""
        try:
            record = json.loads(sample.payload.to_bytes())
        except json.JSONDecodeError:
            return
        if isinstance(record, dict):
            name = str(sample.key_expr).rsplit("/", 1)[-1]
            self._inbox.put(_MetaReply(name, {str(k): str(v) for k, v in record.items()}))

    def _report(self) -> RecordReport:
        lost: Counter[str] = Counter()
        total: Counter[str] = Counter()
        for k in self._seq.streams():
            t = topic_of_key(self._s.rig_id, k)
            for name in ("missed", "missed_start", "reordered", "unsequenced"):
                total[name] += self._seq.count(name, k)
            lost[t.name if t else k] += self._seq.count("missed", k) + self._seq.count(
                "missed_start", k
            )
        lost.update(self._tail_lost)
        return RecordReport(
            files=tuple(self._files),
            received=dict(self._received),
            lost={t: n for t, n in lost.items()},
            invalid={t: dict(c) for t, c in self._invalid.items()},
            duplicates=total["reordered"],
            unsequenced=total["unsequenced"],
            foreign=self._foreign,
            details={
                "sequence gaps": total["missed"],
                "missed at start": total["missed_start"],
                "tail": sum(self._tail_lost.values()),
            },
        )
