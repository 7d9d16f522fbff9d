"""``twin bench``: speed figures measured side by side in one run.

Simulator: 60 s of the seed 000 string (52 elements) in full stick-slip (model 1 law,
120 rpm, 244.2 kN, from rest), run by each side of the comparison:

* the project's variants of its fixed-step scheme (``PROJECT_VARIANTS``; exact matrix
  exponential of the string, exact hold and implicit slip at the bit), at the 5 ms step:
  the compiled loop (``twin.sim.kernel``, the default) and the Python loop it is tested
  against (``sim_speedup_vs_numpy``: how much faster the compiled one is);
* its peers, ``solve_ivp`` on the same string with the bit law regularized as
  T(w) tanh(|w| / eps) (seed 003_9ed0fe971ef462ea Eq. 4-2, ``twin.sim.reference``): LSODA
  (Adams / BDF switching on stiffness) and Radau (implicit Runge-Kutta, order 5), both with
  the ODE's analytic Jacobian, and RK45 (explicit, no Jacobian) for reference only.

Accuracy is the RMS bit-speed error, in % of SRPM on the 10 ms output grid, against one
reference: the project's unregularized model run by its own scheme at an 80x finer step
(first order through the stick transitions, so its error is about its difference from
the run at twice its step, reported as ``sim_reference_convergence_pct``). Each peer walks
``PEER_LADDER`` from loose to tight and is timed at the first rung whose error is at most
the first project variant's (matched accuracy), else at its most accurate rung
(``*_matched_accuracy`` false). The regularization bounds how close a peer can come (its
exact solution is about 37 % SRPM per rad/s of eps from the unregularized one), so eps
narrows with the tolerance. Every side is run once to be scored, then ``repeat`` times to
be timed (``_timed``), on one BLAS thread.
"""

from __future__ import annotations

import functools
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from threadpoolctl import threadpool_limits

from replay.inbox import Inbox
from replay.service import Runtime, ServiceSettings, Worker, wait_alive
from replay.topics import BIT_STATE, SURFACE
from replay.units import RAD_S_PER_RPM
from twin.analysis.modes import natural_frequencies
from twin.analysis.stick_slip import stick_slip_index_pct
from twin.data import model_path, rig_path
from twin.physics.model import Model, load_model
from twin.rig import LumpedChain, load_rig
from twin.sim.reference import simulate_reference
from twin.sim.simulator import Drive, SimResult, simulate

SRPM_RPM = 120.0
WOB_N = 244.2e3
DURATION_S = 60.0
DT_S = 0.005
OUTPUT_DT_S = 0.01
# DT_S / 20 and / 40 differ by 0.018 % SRPM, / 80 from / 40 by 0.015 %: beside the 0.8 % of
# the 5 ms step, the reference's error is a few % of the errors it scores.
REFERENCE_REFINEMENT = 80
# (rtol, eps in rad/s) from loose to tight; atol = rtol * ATOL_PER_RTOL (rad/s, rad).
PEER_LADDER = ((1e-3, 1e-2), (1e-4, 1e-2), (1e-5, 3e-3), (1e-6, 1e-3))
ATOL_PER_RTOL = 1e-2


class SimulateFn(Protocol):
    """A run of the project's fixed-step scheme, called as ``simulate``."""

    def __call__(
        self,
        chain: LumpedChain,
        model: Model,
        drive: Drive,
        *,
        duration_s: float,
        dt_s: float,
        start: str,
        record_every: int,
    ) -> SimResult: ...


# The project's implementations of its scheme, each a row of the bench. The first sets the
# accuracy the peers must match and the CPU time the speedups divide by; its figures are
# the ``sim_*`` keys, the others' ``sim_<name>_*``.
PROJECT_VARIANTS: dict[str, SimulateFn] = {
    "compiled": functools.partial(simulate, compiled=True),
    "numpy": functools.partial(simulate, compiled=False),
}
# The peers: solve_ivp method and whether it gets the analytic Jacobian.
PEERS: dict[str, tuple[str, bool]] = {
    "lsoda": ("LSODA", True),
    "radau": ("Radau", True),
    "rk45": ("RK45", False),
}


@dataclass(frozen=True)
class Timing:
    """CPU (process) and wall time of ``repeat`` calls: best and median, in s."""

    cpu_best_s: float
    cpu_median_s: float
    wall_best_s: float
    wall_median_s: float


def _timed(fn: Callable[[], Any], repeat: int) -> tuple[Timing, Any]:
    """``repeat`` calls of ``fn`` timed alike (the last one's result): the same for every
    side. CPU time is what "on one core" means and is not inflated by other work on the
    machine; wall time is reported beside it."""
    cpu: list[float] = []
    wall: list[float] = []
    out = None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    timing = Timing(min(cpu), statistics.median(cpu), min(wall), statistics.median(wall))
    return timing, out


def _rms_pct(a: SimResult, ref: SimResult) -> float:
    n = min(a.t_s.size, ref.t_s.size)
    if not np.allclose(a.t_s[:n], ref.t_s[:n]):
        raise ValueError("runs are not on one time grid")
    err = a.omega_bit_rad_s[:n] - ref.omega_bit_rad_s[:n]
    return float(np.sqrt(np.mean(err**2)) / (SRPM_RPM * RAD_S_PER_RPM) * 100.0)


@dataclass(frozen=True)
class Rung:
    """One setting of a side: what it is (for the report) and the run."""

    settings: dict[str, float]
    run: Callable[[], SimResult]


# A side's figures, in the JSON as ``<prefix>_<figure>`` (``sim_cpu_s``, ``lsoda_rtol``).
SIDE_FIGURES = (
    "rtol",
    "regularization_rad_s",
    "rms_error_vs_reference_pct",
    "matched_accuracy",
    "cpu_s",
    "cpu_median_s",
    "wall_s",
    "wall_median_s",
)


def _score_and_time(
    rungs: list[Rung], target_pct: float | None, reference: SimResult, repeat: int
) -> tuple[dict[str, Any], SimResult]:
    """Score the rungs in order against ``reference`` up to the first whose error is at most
    ``target_pct`` (with none, the first rung), else take the most accurate; time that one.
    Returns its row (settings, error, matched, times, the ladder walked) and its run."""
    ladder: list[dict[str, float]] = []
    for rung in rungs:
        ladder.append({**rung.settings, "error_pct": _rms_pct(rung.run(), reference)})
        if target_pct is None or ladder[-1]["error_pct"] <= target_pct:
            break
    matched = target_pct is None or ladder[-1]["error_pct"] <= target_pct
    i = (
        len(ladder) - 1
        if matched
        else min(range(len(ladder)), key=lambda k: ladder[k]["error_pct"])
    )
    timing, result = _timed(rungs[i].run, repeat)
    row: dict[str, Any] = {
        **rungs[i].settings,
        "rms_error_vs_reference_pct": ladder[i]["error_pct"],
        "cpu_s": timing.cpu_best_s,
        "cpu_median_s": timing.cpu_median_s,
        "wall_s": timing.wall_best_s,
        "wall_median_s": timing.wall_median_s,
    }
    if target_pct is not None:
        row.update(matched_accuracy=matched, ladder=ladder)
    return row, result


def bench_simulator(
    repeat: int = 3,
    duration_s: float = DURATION_S,
    peers: tuple[str, ...] = tuple(PEERS),
) -> dict[str, Any]:
    """The project's variants and the ``peers`` (keys of ``PEERS``) on ``duration_s`` of the
    stick-slip run, each timed over ``repeat`` runs on one BLAS thread (module doc).

    ``sim_sides`` holds one row per side, the project's variants first: its figures
    (``SIDE_FIGURES``), ``cpu_over_project`` (its best CPU time over the first variant's;
    for a peer, ``sim_speedup_vs_<peer>``) and its median counterpart, and for a peer its
    method, Jacobian and the ladder it walked."""
    with threadpool_limits(limits=1):
        return _bench_simulator(repeat, duration_s, peers)


def _bench_simulator(repeat: int, duration_s: float, peers: tuple[str, ...]) -> dict[str, Any]:
    chain = load_rig(rig_path("field-5200m"))
    model = load_model(model_path("field-model1"))
    drive = Drive.constant(SRPM_RPM, WOB_N)

    def project(fn: SimulateFn, dt: float) -> Callable[[], SimResult]:
        return lambda: fn(
            chain,
            model,
            drive,
            duration_s=duration_s,
            dt_s=dt,
            start="rest",
            record_every=round(OUTPUT_DT_S / dt),
        )

    def peer(method: str, jacobian: bool, rtol: float, eps: float) -> Callable[[], SimResult]:
        return lambda: simulate_reference(
            chain,
            model,
            drive,
            duration_s=duration_s,
            start="rest",
            method=method,
            rtol=rtol,
            atol=rtol * ATOL_PER_RTOL,
            output_dt_s=OUTPUT_DT_S,
            regularization_rad_s=eps,
            jacobian=jacobian,
        )

    dt_ref = DT_S / REFERENCE_REFINEMENT
    reference = project(simulate, dt_ref)()
    convergence = _rms_pct(project(simulate, 2 * dt_ref)(), reference)
    sides: list[dict[str, Any]] = []
    results: list[SimResult] = []
    for name, fn in PROJECT_VARIANTS.items():
        row, result = _score_and_time([Rung({}, project(fn, DT_S))], None, reference, repeat)
        prefix = f"sim_{name}" if sides else "sim"
        sides.append({"side": name, "prefix": prefix, "method": "fixed step", **row})
        results.append(result)
    primary = sides[0]
    for name in peers:
        method, jacobian = PEERS[name]
        rungs = [
            Rung({"rtol": rtol, "regularization_rad_s": eps}, peer(method, jacobian, rtol, eps))
            for rtol, eps in PEER_LADDER
        ]
        row, _ = _score_and_time(rungs, primary["rms_error_vs_reference_pct"], reference, repeat)
        sides.append({"side": name, "prefix": name, "method": method, "jacobian": jacobian, **row})
    for side in sides:
        side["cpu_over_project"] = side["cpu_s"] / primary["cpu_s"]
        side["cpu_median_over_project"] = side["cpu_median_s"] / primary["cpu_median_s"]

    rpm = results[0].after(duration_s - 20.0).omega_bit_rad_s / RAD_S_PER_RPM
    out: dict[str, Any] = {
        "sim_elements": chain.n_elements,
        "sim_duration_s": duration_s,
        "sim_dt_s": DT_S,
        "sim_reference_dt_s": dt_ref,
        "sim_reference_convergence_pct": convergence,
        "sim_repeat": repeat,
        "sim_realtime_factor": duration_s / primary["cpu_s"],
        "sim_realtime_factor_wall": duration_s / primary["wall_s"],
        "sim_ss_pct": stick_slip_index_pct(rpm, SRPM_RPM),
    }
    for side in sides:
        out.update({f"{side['prefix']}_{k}": side[k] for k in SIDE_FIGURES if k in side})
    for side in sides[1:]:
        out[f"sim_speedup_vs_{side['side']}"] = side["cpu_over_project"]
        out[f"sim_speedup_vs_{side['side']}_median"] = side["cpu_median_over_project"]
    out["sim_sides"] = sides
    return out


def bench_modes(repeat: int = 5) -> dict[str, Any]:
    chain = load_rig(rig_path("field-5200m"))
    timing, _ = _timed(lambda: natural_frequencies(chain, "free", 6), repeat)
    return {"modes_wall_s": timing.wall_best_s, "modes_elements": chain.n_elements}


def run_all(quick: bool = False) -> dict[str, Any]:
    figures: dict[str, Any] = {}
    # quick: one timed run a side and the slow RK45 left out
    peers = tuple(p for p in PEERS if p != "rk45") if quick else tuple(PEERS)
    figures.update(bench_simulator(repeat=1 if quick else 3, peers=peers))
    figures.update(bench_modes())
    figures.update(bench_estimator(duration_s=20.0 if quick else 60.0))
    figures.update(bench_service(duration_s=6.0 if quick else 20.0))
    figures.update(bench_alerts())
    figures.update(bench_diagnose(duration_s=30.0 if quick else DIAGNOSE_LOG_S))
    return figures


DIAGNOSE_LOG_S = 120.0


def bench_diagnose(duration_s: float = DIAGNOSE_LOG_S) -> dict[str, Any]:
    """``twin diagnose`` of a generated field log (``_field_log``) with the field model,
    one job, one BLAS thread: CPU time of the whole command with the compiled simulator
    loop and with the Python one (``LOOP_ENV``), run one after the other, and whether
    the two answer alike."""
    import json
    import os
    import resource
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    from twin.sim.simulator import LOOP_ENV

    def run(loop: str, log: Path, out: Path) -> tuple[float, dict[str, Any]]:
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        env[LOOP_ENV] = loop
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        args = ("--model", str(model_path("field-model1")), "--jobs", "1")
        subprocess.run(
            [sys.executable, "-m", "twin", "diagnose", str(log), "--out", str(out), *args],
            env=env,
            check=True,
            capture_output=True,
        )
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        return cpu, json.loads((out / "diagnosis.json").read_text())

    with tempfile.TemporaryDirectory() as d:
        log = _field_log(Path(d) / "f.mcap", duration_s)
        compiled_cpu, compiled = run("compiled", log, Path(d) / "compiled")
        python_cpu, python = run("python", log, Path(d) / "python")
    return {
        "diag_log_s": duration_s,
        "diag_cpu_s": compiled_cpu,
        "diag_python_cpu_s": python_cpu,
        "diag_speedup_vs_python": python_cpu / compiled_cpu,
        "diag_same_verdict": compiled["verdict"] == python["verdict"],
    }


def _field_log(path: Any, duration_s: float) -> Any:
    from twin.generator import GenerateSettings, generate

    generate(GenerateSettings("field", duration_s=duration_s, seed=1, surface_hz=50.0), path)
    return path


def bench_estimator(duration_s: float = 30.0) -> dict[str, Any]:
    """Per-message processing time of the twin's filter + smoother (field, 50 Hz surface
    and downhole), as the service's worker runs it (the smoother in its own process),
    beside the same with the smoother in the worker's process (``est_inproc_*``)."""
    import tempfile
    from pathlib import Path

    from replay import codec
    from replay.mcaplog import read_log
    from twin.estimate.config import FilterConfig
    from twin.estimate.estimator import Estimator
    from twin.estimate.offline import config_for_log
    from twin.services.smoother_process import SmootherProcess

    with tempfile.TemporaryDirectory() as d:
        log = read_log(_field_log(Path(d) / "f.mcap", duration_s))
    dec = codec.Decoder(clock_ns=None)
    messages = [
        dec.decode(m.topic, m.data)
        for m in log.in_time_order()
        if m.topic in ("surface", "downhole")
    ]
    rig, model = load_rig(rig_path("field-5200m")), load_model(model_path("field-model1"))
    config = config_for_log(log, FilterConfig())

    def run(est: Estimator) -> tuple[list[float], float]:
        times = []
        t_all = time.perf_counter()
        for msg in messages:
            t0 = time.perf_counter()
            est.push(msg)  # type: ignore[arg-type]
            times.append(time.perf_counter() - t0)
        return times, time.perf_counter() - t_all

    inproc_times, inproc_wall = run(Estimator(rig, model, config))
    smoother = SmootherProcess()
    try:
        est = Estimator(rig, model, config, smoother=smoother.new_chain)
        smoother.start(est.filter.n)
        times, wall = run(est)
    finally:
        smoother.close()
    ms, inproc_ms = np.array(times) * 1e3, np.array(inproc_times) * 1e3
    return {
        "est_messages": len(times),
        "est_processing_p50_ms": float(np.percentile(ms, 50)),
        "est_processing_p99_ms": float(np.percentile(ms, 99)),
        "est_realtime_factor": duration_s / wall,
        "est_inproc_processing_p50_ms": float(np.percentile(inproc_ms, 50)),
        "est_inproc_processing_p99_ms": float(np.percentile(inproc_ms, 99)),
        "est_inproc_realtime_factor": duration_s / inproc_wall,
        "est_speedup_smoother_process": inproc_wall / wall,
        "est_smoother_dropped": smoother.dropped + smoother.lost,
    }


def bench_service(duration_s: float = 10.0) -> dict[str, Any]:
    """The live service as deployed, on loopback: ``twin router`` and ``twin run`` in their
    own processes, the replay here. Latency from the replay's publish of a surface sample
    to the receipt of its bit_state at 1x (surface only, so no stream holds the reorder
    window); the per-sample processing p99 is the service's own figure (its final health
    report); and whether it keeps up at 20x (nothing dropped, a bit_state per sample).
    ``svc_fused_*``: the same with the downhole stream, whose samples reach the twin a
    clock offset (0.35 s in the field log) after the surface samples of the same time;
    each surface sample waits for them in the reorder window, so its latency is that
    offset, not processing.

    The baseline, measured the same way in the same run: a relay process with the twin's
    receive path (callback enqueues, the runtime's loop publishes) and no work, sending each
    surface payload straight back. What the transport and the host's scheduling cost any
    Zenoh service here, the relay's figures show; ``svc_1x_e2e_*_over_relay`` is the
    twin's share."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    from replay.mcaplog import read_log
    from replay.zenoh_io import ZenohSettings, free_endpoint, open_when_up
    from twin.services.twin_service import SERVICE as TWIN_SERVICE

    def start(*args: str) -> subprocess.Popen[bytes]:
        return subprocess.Popen(
            [sys.executable, "-m", *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )

    endpoint = free_endpoint()
    out: dict[str, Any] = {}
    procs = [start("twin", "router", "--listen", endpoint)]
    try:
        with tempfile.TemporaryDirectory() as d:
            log = read_log(_field_log(Path(d) / "f.mcap", duration_s))
        session = open_when_up(ZenohSettings("client", connect=(endpoint,)), ROUTER_UP_S)
        runs = (
            ("relay", "1x", 1.0),
            ("svc", "1x", 1.0),
            ("svc", "20x", 20.0),
            ("svc_fused", "1x", 1.0),
            ("svc_fused", "20x", 20.0),
        )
        for who, label, rate in runs:
            rig_id = f"bench-{who}-{label}"
            if who == "relay":
                args = ("twin.bench", "relay", endpoint, rig_id)
                service = RELAY_SERVICE
            else:
                args = ("twin", "run", "--rig", str(rig_path("field-5200m")), "--model")
                args += (str(model_path("field-model1")), "--rig-id", rig_id)
                args += ("--connect", endpoint)
                args += () if who == "svc_fused" else ("--no-downhole",)
                service = TWIN_SERVICE
            procs.append(start(*args))
            figures = _e2e_run(session, log, rig_id, rate, service, procs[-1])
            out.update({f"{who}_{label}_{k}": v for k, v in figures.items()})
        session.close()
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)
    for q in ("p50", "p99"):
        out[f"svc_1x_e2e_{q}_over_relay"] = (
            out["svc_1x_e2e_" + q + "_ms"] / out[f"relay_1x_e2e_{q}_ms"]
        )
    return out


RELAY_SERVICE = "relay"
ROUTER_UP_S = 20.0
SERVICE_UP_S = 30.0


def _e2e_run(
    session: Any, log: Any, rig_id: str, rate: float, service: str, proc: Any
) -> dict[str, Any]:
    """Replay the log's surface samples at ``rate`` to ``service`` (the process ``proc``)
    and time each one from its publish to the receipt of the answer carrying its ``t_ns``;
    the service's final health, when it reports one, gives its own counters."""
    import json
    import threading

    from replay import codec
    from replay.player import ReplaySettings, replay_log
    from replay.topics import HEALTH, key

    got: dict[int, float] = {}
    pub_times: dict[int, float] = {}
    final: list[dict[str, Any]] = []
    lock = threading.Lock()

    def on_answer(sample: Any) -> None:
        t = time.perf_counter()
        t_ns = json.loads(sample.payload.to_bytes())["t_ns"]
        with lock:
            got[t_ns] = t

    # the publish time of each surface sample, through a matching subscriber on the
    # publishing session (same process clock, no change to the player)
    def on_surface(sample: Any) -> None:
        pub_times[json.loads(sample.payload.to_bytes())["t_ns"]] = time.perf_counter()

    def on_health(sample: Any) -> None:
        msg = codec.parse(HEALTH.name, sample.payload.to_bytes())
        if isinstance(msg, codec.Message) and msg["status"] == "finished":
            final.append(dict(msg.fields))

    subs = [
        session.declare_subscriber(key(rig_id, "bit_state"), on_answer),
        session.declare_subscriber(key(rig_id, "surface"), on_surface),
        session.declare_subscriber(key(rig_id, HEALTH.name, service), on_health),
    ]
    wait_alive(session, rig_id, (service,), SERVICE_UP_S)
    n_surface = log.counts()["surface"]
    settings = ReplaySettings(rig_id, rate=rate, progress=False, wait_subscriber_s=5.0)
    replay_log(log, session, settings)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and len(got) < n_surface:
        time.sleep(0.05)
    proc.terminate()
    proc.wait(timeout=30)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not final and service != RELAY_SERVICE:
        time.sleep(0.05)
    for sub in subs:
        sub.undeclare()
    counters = final[0]["counters"] if final else {}
    lat = np.array([got[t] - pub_times[t] for t in got if t in pub_times]) * 1e3
    out: dict[str, Any] = {"answers": len(got), "surface_samples": n_surface}
    if final:
        out["dropped"] = int(counters.get("dropped_queue_full", 0))
        out["processing_p99_ms"] = counters.get("processing_p99_us", 0) / 1e3
        out["kept_up"] = len(got) == n_surface and out["dropped"] == 0
    if len(lat):
        out["e2e_p50_ms"] = float(np.percentile(lat, 50))
        out["e2e_p99_ms"] = float(np.percentile(lat, 99))
    return out


def relay(endpoint: str, rig_id: str) -> None:
    """The baseline service of ``bench_service``: the twin's receive path (a callback that
    enqueues into an inbox that wakes the worker, on the service runtime) with no work,
    answering each surface sample with its own payload on ``bit_state``; until SIGTERM."""
    from replay.zenoh_io import ZenohSettings, open_session, stop_on_signals

    session = open_session(ZenohSettings("client", connect=(endpoint,)))
    settings = ServiceSettings(rig_id, RELAY_SERVICE, health_every_s=None)
    with stop_on_signals() as stop:
        Runtime(session, settings, _Relay()).run(stop)
    session.close()


class _Relay(Worker):
    def __init__(self) -> None:
        self._inbox: Inbox[bytes] = Inbox(idle_s=0.1, wake=True)
        self._pub: Any = None

    def declare(self, rt: Runtime) -> None:
        self._pub = rt.publisher(rt.key(BIT_STATE.name), BIT_STATE.schema_name)
        rt.payload_subscriber(rt.key(SURFACE.name), lambda payload, _: self._inbox.put(payload))

    def work(self, wait: bool) -> int:
        items = self._inbox.take(wait)
        for payload in items:
            self._pub.put(payload)
        return len(items)

    def pending(self) -> int:
        return len(self._inbox)


def bench_alerts() -> dict[str, Any]:
    """Alert node on a generated Aberdeen log (stable, stick-slip at 20 rpm, stable, then a
    +25 % formation change at 100 s): wall time per step, latency of each alert from the
    sample that triggers it (the step that emits it), and the data-time delays against the
    log's truth (stick-slip raise/clear in periods, formation change in s)."""
    import tempfile
    from pathlib import Path

    from replay.checked import open_checked
    from twin.alerts.node import NodeConfig, NodeState, step
    from twin.alerts.offline import bit_radius_of, log_t0_ns, merged_inputs, records
    from twin.alerts.scoring import class_accuracy, episodes, truth_index
    from twin.alerts.stickslip import StickSlipSettings
    from twin.generator import GenerateSettings, generate

    t_change = 100.0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "alerts.mcap"
        effect = ("formation_change", {"t": t_change, "mu_scale": 1.25})
        generate(GenerateSettings("aberdeen-onoff", seed=1, effects=(effect,)), path)
        checked = open_checked(path)
    log = checked.log
    t0 = log_t0_ns(log)
    # the messages the command feeds the node: checked, in record-time order
    messages = list(merged_inputs([checked]))
    state = NodeState(config=NodeConfig(bit_radius_m=bit_radius_of(log)))
    step_s: list[float] = []
    trigger_s: list[float] = []
    alerts: list[dict[str, Any]] = []
    for msg in messages:
        start = time.perf_counter()
        state, out = step(state, msg)
        wall = time.perf_counter() - start
        step_s.append(wall)
        if out:
            trigger_s.append(wall)
            alerts.extend(out)
    recs = records(alerts, t0)
    truth = truth_index(log, t0)
    (ep,) = episodes(truth)
    ss = next(r for r in recs if r["kind"] == "stick_slip")
    fc = [r for r in recs if r["kind"] == "formation_change"]
    steps = np.array(step_s)
    return {
        "alerts_messages": len(messages),
        "alerts_step_us_mean": float(steps.mean() * 1e6),
        "alerts_step_us_p99": float(np.percentile(steps, 99) * 1e6),
        "alerts_trigger_latency_us_max": float(max(trigger_s) * 1e6),
        "alerts_ss_period_s": truth.period_s,
        "alerts_ss_raise_delay_periods": (ss["t_raise_s"] - ep.onset_s) / truth.period_s,
        "alerts_ss_clear_delay_periods": (ss["t_clear_s"] - ep.end_s) / truth.period_s,
        "alerts_ss_class_accuracy": class_accuracy(
            ss, truth, StickSlipSettings(), float(truth.t_s[-1])
        ),
        "alerts_formation_delay_s": fc[0]["t_raise_s"] - t_change if fc else None,
    }


FLEET_LOGS = (2, 5, 10, 20)
FLEET_WORKERS = (1, 2)
FLEET_LOG_S = 10.0


def fleet_logs(where: Any, n: int, duration_s: float = FLEET_LOG_S) -> list[Any]:
    """``n`` field logs of ``duration_s`` (seeds 1..n) in the directory ``where``."""
    from pathlib import Path

    from twin.generator import GenerateSettings, generate

    logs = [Path(where) / f"field-{seed:02d}.mcap" for seed in range(1, n + 1)]
    for seed, log in enumerate(logs, 1):
        generate(GenerateSettings("field", duration_s=duration_s, seed=seed), log)
    return logs


def estimate_batch(client: Any, logs: Any, out: Any) -> Any:
    """``twin estimate`` (model 1) over ``logs`` on ``client``'s cluster: the ``Batch``."""
    from twin.cli import build_parser
    from twin.cli.estimate import FLEET
    from twin.fleet import run_batch

    argv = ["estimate", *map(str, logs), "--model", str(model_path("field-model1"))]
    args = build_parser().parse_args([*argv, "--out", str(out)])
    return run_batch(client, FLEET, args, logs, out)


def bench_fleet(
    counts: tuple[int, ...] = FLEET_LOGS,
    workers: tuple[int, ...] = FLEET_WORKERS,
    duration_s: float = FLEET_LOG_S,
) -> list[dict[str, Any]]:
    """How a batch's cost grows with its logs and workers: ``twin estimate`` over 2, 5, 10
    and 20 field logs on a local cluster of 1 and 2 workers (started before the clock
    runs). ``cpu_s`` is the sum of the tasks' CPU times, ``wall_s`` the batch's wall time;
    ``efficiency`` is ``cpu_s / (workers * wall_s)``, 1 when every worker computes all the
    time; ``busy`` the share of the workers' wall time spent in the tasks (``Batch.busy``),
    which other work on the machine does not lower."""
    import tempfile
    from pathlib import Path

    from twin.fleet import connect

    rows = []
    with tempfile.TemporaryDirectory() as d:
        logs = fleet_logs(Path(d), max(counts), duration_s)
        for n_workers in workers:
            with connect(None, n_workers) as client:
                for n in counts:
                    batch = estimate_batch(client, logs[:n], Path(d) / f"out-{n_workers}-{n}")
                    rows.append(
                        {
                            "workers": n_workers,
                            "logs": n,
                            "log_s": duration_s,
                            "failed": batch.failed,
                            "cpu_s": batch.cpu_s,
                            "wall_s": batch.wall_s,
                            "efficiency": batch.cpu_s / (n_workers * batch.wall_s),
                            "busy": batch.busy,
                        }
                    )
    return rows


if __name__ == "__main__":
    import sys

    if sys.argv[1:2] != ["relay"] or len(sys.argv) != 4:
        raise SystemExit("usage: python -m twin.bench relay ENDPOINT RIG_ID")
    relay(sys.argv[2], sys.argv[3])
