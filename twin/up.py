"""``twin up``: the whole rig-side chain on one machine, from a log to a recording and a report.

1. The log: the one given, or a generated field log (scenario ``field``, seed 000 well)
   whose truth model adds a formation change (``formation_change`` effect, harder rock
   from ``FORMATION_AT`` of the run, seed 004_54ebcbd05eef0e09 Sect. 4); cached in the
   output directory under a name that holds its settings.
2. Services, each a separate ``python -m twin`` process, started in this order and each
   awaited on its ready line: ``twin router`` on a free loopback port, ``twin record``,
   ``twin run`` (the twin), ``twin alerts``, then ``twin replay``.
3. A live view of the rig (``twin.status.Observer``) refreshed every ``REFRESH_S`` on a
   terminal, a compact line every ``LINE_EVERY_S`` otherwise.
4. When the replay ends (its process exits) or on SIGINT/SIGTERM: the twin and the alert
   node finish their queues, then the services stop in order (replay, twin, alerts,
   recorder, router; SIGTERM, bounded waits, SIGKILL after), the recording is checked with
   ``replay.mcaplog.read_log`` and ``twin diagnose`` writes its report on it.

Children run in their own process group (a terminal's Ctrl-C reaches ``twin up`` only,
which stops them in order) and get SIGTERM if ``twin up`` itself dies (Linux
``PR_SET_PDEATHSIG``). Every child's output goes to ``<run>/logs/<service>.log``.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import IO

from replay.mcaplog import Log, read_log
from replay.player import parse_rate
from replay.scenario import scenario_of
from replay.topics import ALERT, BIT_STATE, META_RIG, check_rig_id
from replay.zenoh_io import ZenohSettings, open_session
from twin.data import model_path, rig_path
from twin.errors import EXPECTED_ERRORS, TwinError
from twin.generator import GenerateSettings, generate
from twin.generator.scenarios import SCENARIOS
from twin.status import Observer, RigStatus, alert_text, filter_text, rate_text

DEMO_SCENARIO = "field"
DEMO_DURATION_S = 240.0
# The alert node learns a stick-slipping formation for about 90 s after the stick-slip
# raise (twin.alerts.formation), and again after the scenario's WOB step at half the run;
# a change between the two is one it can see.
FORMATION_AT = 0.46
FORMATION_MU_SCALE = 1.5
REFRESH_S = 0.5
LINE_EVERY_S = 5.0
SETTLE_TIMEOUT_S = 10.0
SETTLE_QUIET_S = 2.2  # a little over two health periods (1 s)
# Inputs each service took from the replay: the twin's processed messages; the alert
# node's received ones less the stale estimates the twin sends once its input stops.
SETTLE_COUNTS = {"twin": ("processed", ""), "alerts": ("received", "stale_bit_state")}
DIAGNOSE_TIMEOUT_S = 900.0
PR_SET_PDEATHSIG = 1


class UpError(TwinError):
    """A service of ``twin up`` failed to start, died, or left no usable recording."""


@dataclass(frozen=True)
class UpSettings:
    out_dir: Path
    log: Path | None = None  # None: the generated demo log
    rate: str = "10"
    duration_s: float | None = None  # generated log length; with a log, the replay's end
    rig_id: str = "demo"
    seed: int = 0
    rig: str | None = None  # default: the log's scenario's (or its rig record)
    model: str | None = None  # default: the log's scenario's
    effects: str | None = None  # diagnosis candidates (default: all)
    live: bool | None = None  # terminal view; None: when stdout is a terminal
    report: bool = True
    ready_timeout_s: float = 60.0
    stop_timeout_s: float = 15.0

    def __post_init__(self) -> None:
        parse_rate(self.rate)
        check_rig_id(self.rig_id)
        if self.duration_s is not None and not self.duration_s > 0:
            raise UpError(f"--duration must be > 0 s, got {self.duration_s!r}")


# ------------------------------------------------------------------ the log


def demo_log(
    out_dir: Path, duration_s: float | None, seed: int, say: Callable[[str], None]
) -> Path:
    """The generated demo log in ``out_dir`` (made once per settings, then reused)."""
    duration = duration_s or DEMO_DURATION_S
    t_change = round(FORMATION_AT * duration, 1)
    path = out_dir / (
        f"{DEMO_SCENARIO}-stickslip-formation-{duration:g}s-t{t_change:g}-"
        f"x{FORMATION_MU_SCALE:g}-seed{seed}.mcap"
    )
    if path.exists():
        log = read_log(path)
        if log.complete and not log.damage:
            say(f"log: {path} (cached)")
            return path
    out_dir.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".part")
    effect = ("formation_change", {"t": t_change, "mu_scale": FORMATION_MU_SCALE})
    report = generate(
        GenerateSettings(DEMO_SCENARIO, duration_s=duration, seed=seed, effects=(effect,)),
        partial,
    )
    partial.replace(path)
    say(f"log: {path} (generated: {report.text().split(': ', 1)[1]})")
    return path


def rig_and_model(log: Log, rig: str | None, model: str | None, run_dir: Path) -> tuple[str, str]:
    """Rig and model YAML for a log: given, else its scenario's, else its rig record."""
    scenario = scenario_of(log)
    name = scenario.name if scenario is not None else ""
    sc = SCENARIOS.get(name)
    if rig is None and sc is not None:
        rig = str(rig_path(sc.rig))
    if rig is None and log.metadata.get(META_RIG, {}).get("text"):
        path = run_dir / "rig-from-log.yaml"
        path.write_text(log.metadata[META_RIG]["text"], encoding="utf-8")
        rig = str(path)
    if model is None and sc is not None:
        model = str(model_path(sc.model))
    if rig is None or model is None:
        raise UpError(
            f"{log.path}: no scenario of this package recorded in the log: give "
            + " and ".join(f"--{n} YAML" for n, v in (("rig", rig), ("model", model)) if v is None)
        )
    return rig, model


# ------------------------------------------------------------------ child processes


def free_endpoint() -> str:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _die_with_parent() -> None:
    # In the child between fork and exec: SIGTERM when the parent goes, however it goes.
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class Child:
    """One ``python -m twin`` service; its output goes to a log file and is kept for the
    ready line."""

    def __init__(self, name: str, args: list[str], log_dir: Path) -> None:
        self.name = name
        self.args = args
        self.log_path = log_dir / f"{name}.log"
        self.lines: list[str] = []
        self._new: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        self._file: IO[str] = self.log_path.open("w", encoding="utf-8")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "twin", *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
            process_group=0,
            preexec_fn=_die_with_parent if sys.platform == "linux" else None,
        )
        self._reader = threading.Thread(target=self._read, name=f"read-{name}", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._file.write(line)
            self._file.flush()
            self.lines.append(line.rstrip("\n"))
            self._new.put(line)
        self._new.put(None)

    def tail(self, n: int = 15) -> str:
        return "\n".join(f"    {line}" for line in self.lines[-n:])

    def wait_ready(self, pattern: str, timeout_s: float, abort: threading.Event) -> None:
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            if abort.is_set():
                raise UpError(f"stopped while {self.name} was starting")
            try:
                line = self._new.get(timeout=min(left, 0.2))
            except queue.Empty:
                continue
            if line is None:
                self.proc.wait()
                raise UpError(
                    f"{self.name} exited (code {self.proc.returncode}) before it was ready; "
                    f"its output ({self.log_path}):\n{self.tail()}"
                )
            if rx.search(line):
                return
        raise UpError(
            f"{self.name} printed no ready line ({pattern!r}) within {timeout_s:g} s; "
            f"its output ({self.log_path}):\n{self.tail()}"
        )

    def stop(self, timeout_s: float) -> int:
        """SIGTERM and wait up to ``timeout_s``; SIGKILL after (reported as a failure)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            code = -signal.SIGKILL
        self._close()
        return code

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
        self._close()

    def _close(self) -> None:
        self._reader.join(timeout=5)
        if not self._file.closed:
            self._file.close()


# ------------------------------------------------------------------ the view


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


# ------------------------------------------------------------------ the run


@dataclass(frozen=True)
class UpResult:
    run_dir: Path
    recording: Path | None
    report: Path | None
    codes: dict[str, int]  # exit code of each service
    failures: tuple[str, ...]
    wall_s: float

    @property
    def ok(self) -> bool:
        return not self.failures


class Up:
    """One run of ``twin up``; ``run`` blocks until the replay ends or ``stop`` is set."""

    def __init__(
        self, settings: UpSettings, stop: threading.Event, say: Callable[[str], None]
    ) -> None:
        self.s = settings
        self.stop_event = stop
        self.say = say
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        self.run_dir = settings.out_dir / f"up-{stamp}-{os.getpid()}"
        self.log_dir = self.run_dir / "logs"
        self.rec_dir = self.run_dir / "recording"
        self.children: dict[str, Child] = {}
        self.recording: Path | None = None
        self.report: Path | None = None
        self.codes: dict[str, int] = {}
        self.failures: list[str] = []
        self.live = sys.stdout.isatty() if settings.live is None else settings.live
        self.rig = ""
        self.model = ""
        self._t0 = time.monotonic()
        self._settle_timeout_s = SETTLE_TIMEOUT_S

    def run(self) -> UpResult:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        try:
            self._run()
        except EXPECTED_ERRORS as err:  # a bad log, a service that failed, a lost router
            self.failures.append(str(err))
        finally:
            self._stop_all()
        if self.codes.get("record") is not None:
            self._finish_recording()
        return UpResult(
            self.run_dir,
            self.recording,
            self.report,
            dict(self.codes),
            tuple(self.failures),
            time.monotonic() - self._t0,
        )

    def _start(self, name: str, args: list[str], ready: str | None) -> Child:
        child = Child(name, args, self.log_dir)
        self.children[name] = child
        if ready is not None:
            child.wait_ready(ready, self.s.ready_timeout_s, self.stop_event)
        return child

    def _run(self) -> None:
        s = self.s
        if s.log is None:
            log_path = demo_log(s.out_dir, s.duration_s, s.seed, self.say)
        else:
            log_path = s.log
            self.say(f"log: {log_path}")
        log = read_log(log_path)
        if not log.messages:
            raise UpError(f"{log_path}: the log holds no message")
        rig, model = rig_and_model(log, s.rig, s.model, self.run_dir)
        self.rig, self.model = rig, model
        ep = free_endpoint()
        common = ["--rig-id", s.rig_id, "--connect", ep]
        self._start("router", ["router", "--listen", ep], r"listening on")
        self.say(f"router: {ep}")
        # At full speed the replay outruns the twin: its queue then holds the whole log
        # (a few MB) instead of dropping the oldest, and the wait for it to drain grows.
        counts = log.counts()
        inputs = counts.get("surface", 0) + counts.get("downhole", 0)
        queue = ["--queue-size", str(max(2000, inputs))] if s.rate == "max" else []
        times = [m.log_time_ns for m in log.messages]
        span_s = (max(times) - min(times)) / 1e9
        self._settle_timeout_s = SETTLE_TIMEOUT_S + (span_s / 10 if s.rate == "max" else 0.0)
        # The three start together (each one imports the numerical stack), then each is
        # awaited: the replay starts once all of them listen.
        starting = {
            "record": (
                ["record", *common, "--out", str(self.rec_dir), "--rotate-s", "1e9"],
                r"^recording drill/",
            ),
            "twin": (["run", *common, "--rig", rig, "--model", model, *queue], r": ready$"),
            "alerts": (["alerts", *common, "--rig", rig], r"alerts service ready"),
        }
        for name, (args, _) in starting.items():
            self._start(name, args, None)
        for name, (_, ready) in starting.items():
            self.children[name].wait_ready(ready, self.s.ready_timeout_s, self.stop_event)
        session = open_session(ZenohSettings("client", connect=(ep,)))
        try:
            observer = Observer(session, s.rig_id)
            try:
                end = [] if s.log is None or s.duration_s is None else ["--end", f"{s.duration_s}"]
                replay = self._start(
                    "replay",
                    [
                        "replay",
                        str(log_path),
                        *common,
                        "--rate",
                        s.rate,
                        "--no-progress",
                        "--wait-subscriber",
                        "10",
                        *end,
                    ],
                    None,
                )
                self.say(
                    f"services up in {time.monotonic() - self._t0:.1f} s (logs in "
                    f"{self.log_dir}); replaying at "
                    f"{s.rate}{'x' if s.rate != 'max' else ''}"
                    + ("" if self.live else "; Ctrl-C stops")
                )
                self._watch(observer, replay)
                self._settle(observer)
            finally:
                observer.close()
        finally:
            session.close()

    def _watch(self, observer: Observer, replay: Child) -> None:
        started = time.monotonic()
        next_line = started + LINE_EVERY_S
        while not self.stop_event.wait(REFRESH_S):
            for name, child in self.children.items():
                if name != "replay" and child.proc.poll() is not None:
                    raise UpError(
                        f"{name} exited (code {child.proc.returncode}) while running; its "
                        f"output ({child.log_path}):\n{child.tail()}"
                    )
            done = replay.proc.poll() is not None
            rigs = observer.snapshot()
            rig = rigs[0] if rigs else None
            elapsed = time.monotonic() - started
            if rig is not None and self.live:
                header = (
                    f"twin up: rig {self.s.rig_id}, {elapsed:.0f} s, replay at {self.s.rate}"
                    f"{'x' if self.s.rate != 'max' else ''} (Ctrl-C stops)"
                )
                sys.stdout.write("\x1b[H\x1b[2J" + "\n".join(view_lines(rig, header)) + "\n")
                sys.stdout.flush()
            elif rig is not None and (time.monotonic() >= next_line or done):
                next_line = time.monotonic() + LINE_EVERY_S
                self.say(compact_line(rig, elapsed))
            if done:
                code = replay.proc.returncode
                self.say(f"replay ended (code {code}): " + _last_report(replay))
                if code != 0:
                    raise UpError(
                        f"replay exited with code {code}; its output ({replay.log_path}):\n"
                        f"{replay.tail()}"
                    )
                return
        self.say("stopping (signal)")

    def _settle(self, observer: Observer) -> None:
        """Wait (bounded) until the twin and the alert node have taken their queues: the
        count of inputs they took from the replay stays put over two health reports."""
        deadline = time.monotonic() + self._settle_timeout_s
        marks: dict[str, tuple[int, float]] = {}  # service -> (count, when it last changed)
        while time.monotonic() < deadline and not self.stop_event.is_set():
            now = time.monotonic()
            for r in observer.snapshot():
                for svc in r.services:
                    if svc.service in SETTLE_COUNTS:
                        counted, minus = SETTLE_COUNTS[svc.service]
                        n = svc.counters.get(counted, 0) - svc.counters.get(minus, 0)
                        if marks.get(svc.service, (None,))[0] != n:
                            marks[svc.service] = (n, now)
            if len(marks) == len(SETTLE_COUNTS) and all(
                now - t >= SETTLE_QUIET_S for _, t in marks.values()
            ):
                return
            time.sleep(0.25)

    def _stop_all(self) -> None:
        for name in ("replay", "twin", "alerts", "record", "router"):
            child = self.children.get(name)
            if child is None:
                continue
            code = child.stop(self.s.stop_timeout_s)
            self.codes[name] = code
            if code != 0:
                self.failures.append(
                    f"{name} exited with code {code}; its output ({child.log_path}):\n"
                    f"{child.tail()}"
                )
        for child in self.children.values():  # whatever else is left, on every path
            child.kill()

    def _finish_recording(self) -> None:
        files = sorted(self.rec_dir.glob("*.mcap"))
        if not files:
            self.failures.append(f"{self.rec_dir}: the recorder wrote no file")
            return
        rec = files[-1]
        self.recording = rec
        log = read_log(rec)
        counts = ", ".join(f"{t} {n}" for t, n in sorted(log.counts().items()))
        self.say(f"recording: {rec} ({counts})")
        for topic in (BIT_STATE.name, ALERT.name):
            if not log.counts().get(topic):
                self.say(f"note: the recording holds no {topic} message")
        if self.s.report:
            self._diagnose(rec)

    def _diagnose(self, rec: Path) -> None:
        out = self.run_dir / "report"
        args = ["diagnose", str(rec), "--model", self.model, "--rig", self.rig, "--out", str(out)]
        if self.s.effects:
            args += ["--effects", self.s.effects]
        self.stop_event.clear()  # a signal that stopped the run does not skip the report
        self.say(
            "diagnosing the recording (twin diagnose; a minute or two on a long log, "
            "Ctrl-C skips it) ..."
        )
        child = Child("diagnose", args, self.log_dir)
        self.children["diagnose"] = child
        try:
            deadline = time.monotonic() + DIAGNOSE_TIMEOUT_S
            while child.proc.poll() is None and time.monotonic() < deadline:
                if self.stop_event.wait(0.2):
                    break
        finally:
            code = child.stop(self.s.stop_timeout_s)
        if self.stop_event.is_set():
            self.say("diagnosis skipped (signal): no report")
            return
        report = out / "report.html"
        if code != 0 or not report.exists():
            self.failures.append(
                f"twin diagnose exited with code {code}; its output ({child.log_path}):\n"
                f"{child.tail()}"
            )
            return
        self.report = report
        verdict = next((line for line in child.lines if line.strip()), "")
        self.say(f"diagnosis: {verdict}")
        self.say(f"report: {report} (and {out / 'diagnosis.json'})")


def _last_report(child: Child) -> str:
    return next((line for line in reversed(child.lines) if line.startswith("published")), "")


def run_up(
    settings: UpSettings, stop: threading.Event, say: Callable[[str], None] = print
) -> UpResult:
    return Up(settings, stop, say).run()
