"""Measure the figures the docs quote and render them as the tables the pages include.

``make results`` runs ``twin modes`` and ``twin map`` on the seed 000 string,
``twin bench --json``, ``twin bench --fleet`` and the acceptance tests with
``$DRILL_TWIN_RESULTS`` set (each test appends the figures it measured and accepted, see
``record_result`` in tests/conftest.py), keeps the JSON files in docs/results/ and writes one
Markdown table per file beside them. ``--render`` only rewrites the tables from the JSON
files already there. No figure in the docs is typed by hand.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
# The acceptance tests whose figures the docs quote (the CI seeds; --slow adds the others).
ACCEPTANCE = (
    "tests/estimate/test_filter.py::test_targets_surface_only_and_fused",
    "tests/estimate/test_filter.py::test_a_missing_effect_shows_and_adding_it_brings_the_estimate_back",
    "tests/estimate/test_filter.py::test_wits_rate_stays_consistent_and_says_it_cannot_resolve",
    "tests/estimate/test_corpus.py",
    "tests/analysis/test_coherence.py::test_the_ufrj_motor_speed_carries_the_stick_slip_phase",
    "tests/estimate/test_score.py::test_the_ufrj_import_is_scored_surface_only_against_its_downhole_stream",
    "tests/alerts/test_offline.py::test_stick_slip_raise_clear_and_class_against_truth",
    "tests/alerts/test_offline.py::test_formation_change_detected_within_10_s",
    "tests/alerts/test_offline.py::test_formation_change_in_full_stick_slip_detected_within_10_s",
    "tests/alerts/test_corpus.py",
    "tests/diagnose/test_hidden_effects.py",
    "tests/diagnose/test_measured_inputs.py",
    "tests/faults",
    "tests/wavesim",
)
RIG = "twin/data/rigs/field-5200m.yaml"
MODELS = ("field-model1", "field-model2")
STARTS = ("rest", "steady")
FIELD_SAMPLE = ("120", "244.2e3")  # seed 000 field sample 2: SRPM (rpm), WOB (N)
# The simulator's peers and what each of their figures is.
PEERS = {"lsoda": "LSODA", "radau": "Radau", "rk45": "RK45"}
PEER_FIGURES = {
    "rtol": "rtol at which it matches the simulator's accuracy (or is most accurate)",
    "regularization_rad_s": "regularization width eps there (rad/s)",
    "rms_error_vs_reference_pct": "its error there, % SRPM",
    "matched_accuracy": "reached the simulator's accuracy",
    "cpu_s": "CPU time, best (s)",
    "cpu_median_s": "CPU time, median (s)",
    "wall_s": "wall time, best (s)",
    "wall_median_s": "wall time, median (s)",
}
# twin bench figures: what each is and, where there is one, its target.
BENCH = {
    "sim_realtime_factor": "simulated s per CPU s (best run), 60 s of the seed 000 string",
    "sim_realtime_factor_wall": "the same per wall-clock s",
    "sim_rms_error_vs_reference_pct": "bit speed vs the same scheme at an 80x finer step, % SRPM",
    "sim_reference_convergence_pct": "that reference vs the same at twice its step, % SRPM",
    "sim_ss_pct": "stick-slip index of the run, last 20 s (%)",
    "sim_elements": "elements of the string",
    "sim_duration_s": "simulated time (s)",
    "sim_dt_s": "step (s)",
    "sim_reference_dt_s": "step of the reference (s)",
    "sim_repeat": "timed runs of every side",
    "sim_cpu_s": "CPU time of the run, best (s)",
    "sim_cpu_median_s": "the same, median (s)",
    "sim_wall_s": "wall time of the run, best (s)",
    "sim_wall_median_s": "the same, median (s)",
    **{
        f"sim_speedup_vs_{peer}{q}": f"{name} CPU time / simulator CPU time, {text}"
        for peer, name in {**PEERS, "numpy": "Python loop"}.items()
        for q, text in (("", "best"), ("_median", "median"))
    },
    "sim_numpy_rms_error_vs_reference_pct": "the Python loop's error, % SRPM",
    "sim_numpy_cpu_s": "CPU time of the Python loop, best (s)",
    "sim_numpy_cpu_median_s": "the same, median (s)",
    "sim_numpy_wall_s": "wall time of the Python loop, best (s)",
    "sim_numpy_wall_median_s": "the same, median (s)",
    "modes_wall_s": "modal analysis, 6 modes (s)",
    "modes_elements": "elements of the string it analyses",
    "est_messages": "surface and downhole messages of the log",
    "est_processing_p50_ms": "estimator per message, smoother in its own process, p50 (ms)",
    "est_processing_p99_ms": "the same, p99 (ms)",
    "est_realtime_factor": "estimator speed, x real time",
    "est_inproc_processing_p50_ms": "estimator per message, smoother in process, p50 (ms)",
    "est_inproc_processing_p99_ms": "the same, p99 (ms)",
    "est_inproc_realtime_factor": "the same, x real time",
    "est_speedup_smoother_process": "gain of the smoother process",
    "est_smoother_dropped": "smoother records dropped or lost",
    "svc_1x_e2e_p50_over_relay": "twin service / relay, publish to answer at 1x, p50",
    "svc_1x_e2e_p99_over_relay": "the same, p99",
    "alerts_messages": "messages stepped (Aberdeen log, stick-slip, +25 % formation change)",
    "alerts_step_us_mean": "alert step per message, mean (µs)",
    "alerts_step_us_p99": "the same, p99 (µs)",
    "alerts_trigger_latency_us_max": "triggering sample to alert, max (µs)",
    "alerts_ss_period_s": "stick-slip period of the log (s)",
    "alerts_ss_raise_delay_periods": "stick-slip alert raised after the onset (periods)",
    "alerts_ss_clear_delay_periods": "cleared after the end (periods)",
    "alerts_ss_class_accuracy": "share of the active time with the true class",
    "alerts_formation_delay_s": "formation change alert after the change (s)",
    "diag_log_s": "twin diagnose: length of the generated field log (s)",
    "diag_cpu_s": "twin diagnose, the whole command, one job: CPU time (s)",
    "diag_python_cpu_s": "the same with the simulator's Python loop (s)",
    "diag_speedup_vs_python": "Python loop CPU time / compiled loop CPU time",
    "diag_same_verdict": "both answer with the same verdict",
}
# The service figures: who answered, at which replay rate, what was measured.
SERVICES = {
    "relay": "relay (receive path, no work)",
    "svc": "twin, surface only",
    "svc_fused": "twin, surface and downhole",
}
SERVICE_FIGURES = {
    "surface_samples": "surface samples replayed",
    "answers": "answers received",
    "dropped": "dropped from the queue",
    "kept_up": "an answer for every sample, none dropped",
    "processing_p99_ms": "processing per sample, p99 (ms)",
    "e2e_p50_ms": "publish to answer, p50 (ms)",
    "e2e_p99_ms": "publish to answer, p99 (ms)",
}
BENCH.update(
    {
        **{
            f"{peer}_{what}": f"{name}: {text}"
            for peer, name in PEERS.items()
            for what, text in PEER_FIGURES.items()
        },
    }
)
BENCH.update(
    {
        f"{who}_{rate}_{what}": f"{name} at {rate}: {text}"
        for who, name in SERVICES.items()
        for rate in ("1x", "20x")
        for what, text in SERVICE_FIGURES.items()
    }
)
# The speed targets (they live here, not in unit tests)
TARGETS = {
    "sim_realtime_factor": ">= 2000",
    "sim_speedup_vs_lsoda": ">= 10",
    "diag_speedup_vs_python": ">= 5",
    "diag_same_verdict": "True",
    "svc_1x_processing_p99_ms": "< 5",
    "svc_1x_e2e_p99_ms": "< 20",
    "svc_20x_kept_up": "True",
    "svc_fused_20x_kept_up": "True",
}
# The bench's figures on three pages: simulator, twin and alert node.
BENCH_PARTS = {
    "bench_sim": ("sim_", "modes_", "diag_"),
    "bench_twin": ("est_", "svc", "relay_"),
    "bench_alerts": ("alerts_",),
}


def fmt(value: Any) -> str:
    """Three significant figures; integers, flags and text as they are."""
    if value is None:
        return "–"
    if isinstance(value, bool) or not isinstance(value, float):
        return str(value)
    return f"{value:.3g}"


def table(header: Sequence[str], rows: Iterable[Iterable[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    lines += ["| " + " | ".join(fmt(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def rmse_cov(block: dict[str, float]) -> str:
    """Bit-speed RMSE in % of SRPM with the 2-sigma coverage in brackets."""
    return f"{fmt(block['bit_rpm_rmse_pct_of_srpm'])} ({block['coverage_2sigma']:.3f})"


def params(values: dict[str, float]) -> str:
    return ", ".join(f"{k} {fmt(float(v))}" for k, v in values.items())


def bench_md(part: str) -> Callable[[dict[str, Any]], str]:
    """The bench figures of one part, the described ones in their order, then any other."""
    prefixes = BENCH_PARTS[part]

    def render(figures: dict[str, Any]) -> str:
        # lists are tables of their own (``sim_sides``)
        mine = {
            k: v for k, v in figures.items() if k.startswith(prefixes) and not isinstance(v, list)
        }
        named = [k for k in BENCH if k in mine] + [k for k in mine if k not in BENCH]
        rows = ((f"`{k}`", mine[k], TARGETS.get(k, ""), BENCH.get(k, "")) for k in named)
        return table(("figure", "value", "target", "what"), rows)

    return render


# A table's columns: header and how a row's cell is made from a JSON row.
Row = dict[str, Any]
Columns = Sequence[tuple[str, Callable[[Row], Any]]]


def field(name: str) -> Callable[[Row], Any]:
    return lambda r: r[name]


def rows_md(columns: Columns) -> Callable[[list[Row]], str]:
    """A renderer of JSON rows into a table with these columns."""
    return lambda rows: table(
        [h for h, _ in columns], ([cell(r) for _, cell in columns] for r in rows)
    )


def sim_method(r: Row) -> str:
    """How a side of the simulator bench integrates, with its settings."""
    if "rtol" not in r:
        return f"{r['method']}, {r['side']}"
    jacobian = ", analytic Jacobian" if r["jacobian"] else ""
    return f"{r['method']}{jacobian}, rtol {r['rtol']:g}, eps {r['regularization_rad_s']:g} rad/s"


SIM_SIDES = rows_md(
    [
        ("side", sim_method),
        ("error vs reference (% SRPM)", field("rms_error_vs_reference_pct")),
        ("matched", lambda r: r.get("matched_accuracy", "–")),
        ("CPU best (s)", field("cpu_s")),
        ("CPU median (s)", field("cpu_median_s")),
        ("CPU / simulator's, best", field("cpu_over_project")),
        ("CPU / simulator's, median", field("cpu_median_over_project")),
    ]
)


def periods(value: float | None, none: str) -> str:
    return none if value is None else f"{value:.2f} periods"


MODES = rows_md(
    [
        ("boundary", field("boundary")),
        ("elements", field("elements")),
        ("frequencies (Hz)", lambda r: ", ".join(f"{f:.3g}" for f in r["frequencies_hz"])),
    ]
)
MAPS = rows_md(
    [
        ("model", field("model")),
        ("start", field("start")),
        ("grid points", field("points")),
        ("SS < 25 %", field("below_25")),
        ("SS < 100 %", field("below_100")),
        ("SS at 120 rpm, 244.2 kN", lambda r: f"{r['ss_field_sample_pct']:.0f} %"),
    ]
)
ESTIMATE_TARGETS = rows_md(
    [
        ("log", field("log")),
        ("seed", field("seed")),
        ("surface-only realtime", lambda r: rmse_cov(r["realtime"])),
        ("surface-only smoothed", lambda r: rmse_cov(r["smoothed"])),
        ("fused realtime", lambda r: rmse_cov(r["fused"])),
    ]
)
ESTIMATE_MISSING_EFFECT = rows_md(
    [
        ("model, lumping", field("model")),
        ("seed", field("seed")),
        ("realtime", lambda r: rmse_cov(r["realtime"])),
        ("smoothed", lambda r: rmse_cov(r["smoothed"])),
    ]
)
ESTIMATE_WITS = rows_md(
    [
        ("seed", field("seed")),
        ("surface samples", field("samples")),
        ("realtime", lambda r: rmse_cov(r["realtime"])),
        ("smoothed", lambda r: rmse_cov(r["smoothed"])),
    ]
)
ALERTS_STICK_SLIP = rows_md(
    [
        ("log", field("scenario")),
        ("seed", field("seed")),
        ("period (s)", field("period_s")),
        ("raised after onset", lambda r: periods(r["raise_delay_periods"], "–")),
        (
            "cleared after end",
            lambda r: periods(r["clear_delay_periods"], "still active at the end"),
        ),
        ("class match", lambda r: f"{100 * r['class_accuracy']:.0f} %"),
    ]
)
ALERTS_FORMATION = rows_md(
    [
        ("seed", field("seed")),
        ("change at (s)", field("t_change_s")),
        ("true change", lambda r: f"{100 * (r['mu_scale'] - 1):+.0f} %"),
        ("detected after", lambda r: f"{r['delay_s']:.1f} s"),
        ("mu change", lambda r: f"{r['mu_change_pct']:+.1f} %"),
        ("confidence", lambda r: f"{r['confidence']:.3f}"),
    ]
)
DIAGNOSE_HIDDEN_EFFECTS = rows_md(
    [
        ("log", field("scenario")),
        ("seed", field("seed")),
        ("hidden effect", field("effect")),
        ("fitted", lambda r: params(r["fitted"])),
        ("generating", lambda r: params(r["generating"])),
        ("channel", lambda r: f"`{r['channel']}`"),
        (
            "validation RMSE",
            lambda r: (
                f"{fmt(r['rmse_before'])} -> {fmt(r['rmse_after'])} "
                f"({r['reduction_pct']:.0f} % lower)"
            ),
        ),
    ]
)
DIAGNOSE_NO_HIDDEN_EFFECT = rows_md(
    [
        ("log", field("scenario")),
        ("seed", field("seed")),
        ("best rejected candidate", field("best_rejected")),
        ("its total reduction", lambda r: f"{r['total_reduction_pct']:.1f} %"),
        ("z against input noise", lambda r: f"{r['z_input']:.1f}"),
    ]
)
WAVESIM_CROSSCHECK = rows_md(
    [
        ("quantity", field("quantity")),
        ("wave equation", lambda r: fmt(r["wave"])),
        ("lumped chain", lambda r: fmt(r["lumped"])),
        ("chain", field("lumped_setup")),
        ("difference", lambda r: f"{100 * (r['wave'] / r['lumped'] - 1):+.2f} %"),
    ]
)
WAVESIM_IMPOSED_SPEED = rows_md(
    [
        ("chain's modal ratio", field("modal_ratio")),
        ("chain SS (%) per 20 s", lambda r: ", ".join(f"{v:.0f}" for v in r["chain_ss_pct"])),
        (
            "generator SS (%) per 20 s",
            lambda r: ", ".join(f"{v:.0f}" for v in r["generator_ss_pct"]),
        ),
    ]
)


def measured_against(key: str, digits: int) -> Callable[[Row], str]:
    """'measured -> model (difference)' of a pair of figures."""

    def cell(r: Row) -> str:
        data, model = r[key]
        diff = f" ({100 * (model / data - 1):+.1f} %)" if data else ""
        return f"{data:.{digits}f} -> {model:.{digits}f}{diff}"

    return cell


def alerts_corpus_md(rows: list[Row]) -> str:
    """One row per corpus case, the tuning part first."""

    def opt(key: str, form: str) -> Callable[[Row], str]:
        return lambda r: form.format(r[key]) if key in r else "–"

    rows = sorted(rows, key=lambda r: (r["part"] != "tuning", r["case"]))
    return rows_md(
        [
            ("case", field("case")),
            ("part", field("part")),
            ("stick-slip period (s)", opt("period_s", "{:.2f}")),
            ("raised after onset (periods)", opt("raise_delay_periods", "{:.2f}")),
            ("formation change flagged after (s)", opt("change_delay_s", "{:.1f}")),
            ("mu change found", opt("mu_change_pct", "{:+.1f} %")),
            ("hidden", opt("hidden_mu_change_pct", "{:+.1f} %")),
        ]
    )(rows)


def estimate_corpus_md(rows: list[Row]) -> str:
    """One row per corpus case, the tuning part first: bit-speed RMSE in % of SRPM with the
    coverage in brackets, the better naive baseline, the downhole clock."""

    def est(key: str) -> Callable[[Row], str]:
        return lambda r: f"{fmt(r[key])} ({r[key + '_coverage']:.3f})"

    def clock(r: Row) -> str:
        true_s, found_s = r["clock_s"]
        return f"{true_s:.3f} -> {found_s:.3f}" + ("" if "measured" in r["clock_source"] else " *")

    rows = sorted(rows, key=lambda r: (r["part"] != "tuning", r["case"]))
    return rows_md(
        [
            ("case", field("case")),
            ("part", field("part")),
            ("surface only, real time", est("surface_realtime")),
            ("surface only, smoothed", est("surface_smoothed")),
            ("fused, real time", est("fused_realtime")),
            ("fused, smoothed", est("fused_smoothed")),
            ("better naive baseline", lambda r: fmt(min(r["baselines"].values()))),
            ("downhole clock (s), true -> found", clock),
            ("not asserted", lambda r: ", ".join(f"`{o}`" for o in r["off"])),
        ]
    )(rows)


UFRJ_PHASE = rows_md(
    [
        ("stick-slip frequency (Hz)", field("frequency_hz")),
        ("coherence, motor and bit speed", lambda r: f"{r['coherence']:.4f}"),
        ("at twice the frequency", lambda r: f"{r['harmonic_coherence']:.3f}"),
        ("bit swing per motor swing", field("gain")),
        ("bit's phase against the motor", lambda r: f"{r['phase_deg']:+.1f} deg"),
    ]
)


UFRJ_ESTIMATE = rows_md(
    [
        ("surface only, real time", lambda r: rmse_cov(r["realtime"])),
        ("surface only, smoothed", lambda r: rmse_cov(r["smoothed"])),
        ("baseline: top speed", lambda r: fmt(r["baselines"]["top_speed"])),
        ("baseline: mean top speed", lambda r: fmt(r["baselines"]["mean_top_speed"])),
        ("stick_slip_resolved", field("stick_slip_resolved")),
    ]
)


def measured_inputs_md(rows: list[Row]) -> str:
    """One row per corpus case, the tuning part first."""
    rows = sorted(rows, key=lambda r: (r["part"] != "tuning", r["case"]))
    return rows_md(
        [
            ("case", field("case")),
            ("part", field("part")),
            ("hidden", lambda r: ", ".join(f"`{h}`" for h in r["hidden"])),
            ("typical cycle SS (%), log -> model", measured_against("ss_pct", 1)),
            ("mean stick (s), log -> model", measured_against("mean_stick_s", 2)),
            ("time stuck, log -> model", measured_against("stick_fraction", 3)),
            ("base model: SS (%)", measured_against("base_ss_pct", 1)),
            ("base model: mean stick (s)", measured_against("base_mean_stick_s", 2)),
            ("not asserted", lambda r: f"`{r['off']}`" if r["off"] else ""),
        ]
    )(rows)


BENCH_FLEET = rows_md(
    [
        ("workers", field("workers")),
        ("logs", field("logs")),
        ("tasks' CPU (s)", field("cpu_s")),
        ("wall (s)", field("wall_s")),
        ("wall / (CPU / workers)", lambda r: f"{r['workers'] * r['wall_s'] / r['cpu_s']:.2f}"),
        ("workers in the tasks", lambda r: f"{100 * r['busy']:.0f} %"),
        ("failed", field("failed")),
    ]
)


FAULTS = rows_md(
    [
        ("fault", field("fault")),
        ("what is lost", field("lost")),
        ("what reports it", field("reported")),
        ("afterwards", field("after")),
    ]
)


# table (``<name>.md``) -> (the JSON file it is made of, how)
RENDER: dict[str, tuple[str, Callable[[Any], str]]] = {
    "modes": ("modes", MODES),
    "maps": ("maps", MAPS),
    **{part: ("bench", bench_md(part)) for part in BENCH_PARTS},
    "bench_sim_sides": ("bench", lambda figures: SIM_SIDES(figures["sim_sides"])),
    "estimate_targets": ("estimate_targets", ESTIMATE_TARGETS),
    "estimate_missing_effect": ("estimate_missing_effect", ESTIMATE_MISSING_EFFECT),
    "estimate_wits": ("estimate_wits", ESTIMATE_WITS),
    "alerts_stick_slip": ("alerts_stick_slip", ALERTS_STICK_SLIP),
    "alerts_formation_stable": ("alerts_formation_stable", ALERTS_FORMATION),
    "alerts_formation_stick_slip": ("alerts_formation_stick_slip", ALERTS_FORMATION),
    "diagnose_hidden_effects": ("diagnose_hidden_effects", DIAGNOSE_HIDDEN_EFFECTS),
    "diagnose_no_hidden_effect": ("diagnose_no_hidden_effect", DIAGNOSE_NO_HIDDEN_EFFECT),
    "faults": ("faults", FAULTS),
    "bench_fleet": ("bench_fleet", BENCH_FLEET),
    "wavesim_crosscheck": ("wavesim_crosscheck", WAVESIM_CROSSCHECK),
    "wavesim_imposed_speed": ("wavesim_imposed_speed", WAVESIM_IMPOSED_SPEED),
    "measured_inputs": ("measured_inputs", measured_inputs_md),
    "alerts_corpus": ("alerts_corpus", alerts_corpus_md),
    "estimate_corpus": ("estimate_corpus", estimate_corpus_md),
    "ufrj_phase": ("ufrj_phase", UFRJ_PHASE),
    "ufrj_estimate": ("ufrj_estimate", UFRJ_ESTIMATE),
}


def stamp() -> dict[str, Any]:
    """Where and when the figures were measured: they depend on the machine and its load."""

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout

    # the run's own outputs do not make the tree it measured a changed one
    changed = git(
        "status",
        "--porcelain",
        "--",
        ".",
        ":(exclude)docs/results/*.json",
        ":(exclude)docs/results/*.md",
    ).strip()
    commit = git("rev-parse", "--short", "HEAD").strip() + ("-dirty" if changed else "")
    return {
        "date_utc": datetime.now(UTC).strftime("%Y-%m-%d %H:%M"),
        "commit": commit,
        "cpus": os.cpu_count(),
        "load_1min": os.getloadavg()[0],  # other work on the machine slows the timings
        "machine": platform.machine(),
        "python": platform.python_version(),
    }


def keep(name: str, text: str, started: dict[str, Any]) -> None:
    """Write ``<name>.json`` and note in provenance.json where and when (``started``, the
    stamp taken as its measurement began) it was measured."""
    (HERE / f"{name}.json").write_text(text)
    path = HERE / "provenance.json"
    known = json.loads(path.read_text()) if path.exists() else {}
    path.write_text(json.dumps({**known, name: started}, indent=1, sort_keys=True) + "\n")


def twin(*args: str) -> str:
    """Run a ``twin`` command of this tree and return what it printed."""
    return subprocess.run(
        [sys.executable, "-m", "twin", *args], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout


def ss_map(model: str, start: str, out: Path, *grid: str) -> list[list[float]]:
    """``twin map`` of the seed 000 string under ``model``: SS % per (WOB, SRPM) point."""
    model_yaml = f"twin/data/models/{model}.yaml"
    twin("map", RIG, "--model", model_yaml, "--start", start, *grid, "--out", str(out))
    return json.loads(out.read_text())["ss_pct"]


def measure_analysis() -> None:
    """Natural frequencies and the stability maps of the seed 000 string (``twin map``'s
    default grid), and the index at the field sample, which is not on that grid."""
    started = stamp()
    modes = [
        json.loads(twin("modes", RIG, "--boundary", b, "--json")) for b in ("free", "top_fixed")
    ]
    keep("modes", json.dumps(modes, indent=1), started)
    maps = []
    srpm, wob = FIELD_SAMPLE
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "map.json"
        for model, start in ((m, s) for m in MODELS for s in STARTS):
            ss = [v for row in ss_map(model, start, out) for v in row]
            ((at_sample,),) = ss_map(model, start, out, "--srpm", srpm, "--wob", wob)
            maps.append(
                {
                    "model": model,
                    "start": start,
                    "points": len(ss),
                    "below_25": sum(v < 25 for v in ss),
                    "below_100": sum(v < 100 for v in ss),
                    "ss_field_sample_pct": at_sample,
                }
            )
    keep("maps", json.dumps(maps, indent=1), started)


def measure_bench() -> None:
    started = stamp()
    keep("bench", twin("bench", "--json"), started)


def measure_fleet() -> None:
    started = stamp()
    keep("bench_fleet", twin("bench", "--fleet"), started)


def measure_tests(slow: bool, only: Sequence[str] = ()) -> int:
    """Run the acceptance tests (those of ``only`` when given) with the record on; return
    pytest's exit code."""
    unknown = [t for t in only if t not in ACCEPTANCE]
    if unknown:
        raise SystemExit(f"--only {' '.join(unknown)}: not among the acceptance tests {ACCEPTANCE}")
    started = stamp()
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "DRILL_TWIN_RESULTS": tmp}
        marks = [] if slow else ["-m", "not slow"]
        # one worker per core, as make test runs them
        cmd = [sys.executable, "-m", "pytest", "-q", "-n", "auto", *marks, *(only or ACCEPTANCE)]
        done = subprocess.run(cmd, cwd=ROOT, env=env)
        # a test records only once its assertions passed: keep what the others measured
        for path in Path(tmp).glob("*.json"):
            keep(path.stem, path.read_text(), started)
    return done.returncode


def render() -> None:
    stamps = json.loads((HERE / "provenance.json").read_text())
    for name, (source, render_one) in RENDER.items():
        src = HERE / f"{source}.json"
        if not src.exists():
            continue
        s = stamps[source]
        note = (
            f"*Measured by `make results` on {s['date_utc']} UTC at commit `{s['commit']}`, "
            f"{s['cpus']} CPUs ({s['machine']}), load average {s['load_1min']:.1f} at the "
            f"start, Python {s['python']}.*"
        )
        text = render_one(json.loads(src.read_text()))
        (HERE / f"{name}.md").write_text(f"{text}\n\n{note}\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--render", action="store_true", help="only rewrite the tables")
    ap.add_argument("--no-analysis", action="store_true", help="leave modes and maps out")
    ap.add_argument("--no-bench", action="store_true", help="leave the bench out")
    ap.add_argument("--no-fleet", action="store_true", help="leave the fleet batches out")
    ap.add_argument("--no-tests", action="store_true", help="leave the acceptance tests out")
    ap.add_argument("--slow", action="store_true", help="the acceptance tests' extra seeds too")
    ap.add_argument(
        "--only", nargs="+", default=(), metavar="TEST", help="only these acceptance tests"
    )
    args = ap.parse_args()
    tests_code = 0
    if not args.render:
        if not args.no_analysis:
            measure_analysis()
        if not args.no_bench:
            measure_bench()
        if not args.no_fleet:
            measure_fleet()
        if not args.no_tests:
            tests_code = measure_tests(args.slow, args.only)
    render()
    if tests_code:
        raise SystemExit(f"acceptance tests failed (pytest exit code {tests_code})")


if __name__ == "__main__":
    main()
