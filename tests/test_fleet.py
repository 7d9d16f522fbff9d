"""Fleet batch runs on a real Dask ``LocalCluster`` on loopback (2 worker processes, one
thread each): per log the same outputs as the single-log command, a damaged or missing log
reported while the others come out, and the batch's wall time against its CPU time."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from distributed import Client, LocalCluster

from twin.bench import estimate_batch, fleet_logs
from twin.cli import main
from twin.data import model_path
from twin.fleet import Batch, FleetError, expand, is_batch, out_names

MODEL = str(model_path("field-model1"))
# The workers hold numpy to one thread, and a multi-threaded BLAS sums in another order
# (the last digits differ): the single runs compared with them run on one thread too.
ONE_THREAD = {**os.environ, "OMP_NUM_THREADS": "1"}
# The claim: a batch on 2 workers takes at most 1.3x its tasks' CPU time / 2.
WORKERS = 2
WALL_OVER_IDEAL = 1.3


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    """The address of a local cluster of 2 processes, one thread each, on loopback."""
    with LocalCluster(
        n_workers=WORKERS,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        yield cluster.scheduler_address


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A directory of two 10 s field logs (seeds 1, 2) and a damaged one (cut short)."""
    where = tmp_path_factory.mktemp("fleet_logs")
    first, _ = fleet_logs(where, 2)
    (where / "cut.mcap").write_bytes(first.read_bytes()[:3000])
    return where


GOOD = ("field-01", "field-02")


def summary(out: Path) -> dict[str, Any]:
    return json.loads((out / "summary.json").read_text())


def test_a_batch_is_several_paths_a_directory_or_a_pattern(tmp_path: Path) -> None:
    for name in ("a.mcap", "b.mcap", "notes.txt"):
        (tmp_path / name).write_text("")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.mcap").write_text("")
    assert not is_batch([str(tmp_path / "a.mcap")])
    assert not is_batch([str(tmp_path / "missing.mcap")])
    assert all(is_batch(s) for s in ([str(tmp_path)], [str(tmp_path / "*.mcap")], ["x", "y"]))
    logs = expand([str(tmp_path), str(tmp_path / "*.mcap"), str(tmp_path / "gone.mcap")])
    assert logs == [tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "gone.mcap"]
    # each log's outputs have a directory of their own, whatever the stems
    assert out_names([tmp_path / "a.mcap", tmp_path / "sub" / "a.mcap"]) == ["a", "a-2"]
    with pytest.raises(FleetError, match=r"pattern .*\*\.las' matches no file"):
        expand([str(tmp_path / "*.las")])
    with pytest.raises(FleetError, match=r"directory .*sub2 holds no \*\.mcap file"):
        (tmp_path / "sub2").mkdir()
        expand([str(tmp_path / "sub2")])


def test_estimate_batch_is_the_single_runs_and_reports_the_bad_logs(
    scheduler: str,
    logs: Path,
    tmp_path: Path,
    twin: Callable[..., Any],
    twin_any: Callable[..., Any],
) -> None:
    out = tmp_path / "batch"
    missing = logs / "gone.mcap"
    args = ["estimate", str(logs), str(missing), "--model", MODEL, "--out", str(out)]
    proc = twin_any(*args, "--scheduler", scheduler)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "2 of 4 logs failed" in proc.stderr
    rows = {Path(r["log"]).stem: r for r in summary(out)["rows"]}
    assert {n: r["status"] for n, r in rows.items()} == {
        "cut": "failed",
        "field-01": "ok",
        "field-02": "ok",
        "gone": "failed",
    }
    assert "cut.mcap" in rows["cut"]["reason"] and "damaged" in rows["cut"]["reason"]
    assert "gone.mcap: cannot read: No such file" in rows["gone"]["reason"]
    for name in ("cut", "gone", *GOOD):
        assert name in proc.stdout  # the table has a row per log
    for name in GOOD:
        single = tmp_path / f"{name}.mcap"
        done = twin(
            "estimate",
            str(logs / f"{name}.mcap"),
            "--model",
            MODEL,
            "--out",
            str(single),
            env=ONE_THREAD,
        )
        assert (out / name / "estimates.mcap").read_bytes() == single.read_bytes()
        assert rows[name]["figures"]["bit_state"] > 0
        assert rows[name]["cpu_s"] > 0
        # what it printed, but for where it wrote
        printed = (out / name / "stdout.txt").read_text()
        assert printed == done.stdout.replace(str(single), str(out / name / "estimates.mcap"))
        assert (out / name / "stderr.txt").read_text() == done.stderr


def test_alerts_batch_on_the_default_local_cluster_prints_what_single_runs_print(
    logs: Path, tmp_path: Path, twin: Callable[..., Any]
) -> None:
    out = tmp_path / "alerts"
    pattern = str(logs / "field-*.mcap")
    proc = twin("alerts", "--offline", pattern, "--json", "--out", str(out), "--workers", "2")
    got = summary(out)
    assert (got["logs"], got["failed"], got["workers"]) == (2, 0, 2)
    assert "wrote" in proc.stdout
    for name in GOOD:
        single = twin("alerts", "--offline", str(logs / f"{name}.mcap"), "--json", env=ONE_THREAD)
        assert (out / name / "stdout.txt").read_text() == single.stdout
        row = next(r for r in got["rows"] if Path(r["log"]).stem == name)
        assert row["figures"]["stick_slip"] == len(
            [a for a in json.loads(single.stdout)["alerts"] if a["kind"] == "stick_slip"]
        )


def test_diagnose_batch_writes_the_single_run_report_per_log(
    scheduler: str, logs: Path, tmp_path: Path, twin: Callable[..., Any]
) -> None:
    out = tmp_path / "diag"
    log = logs / f"{GOOD[0]}.mcap"
    # a pattern is a batch, even of one log
    pattern = str(logs / f"{GOOD[0]}*.mcap")
    twin("diagnose", pattern, "--model", MODEL, "--out", str(out), "--scheduler", scheduler)
    assert summary(out)["failed"] == 0
    single = tmp_path / "single"
    twin("diagnose", str(log), "--model", MODEL, "--out", str(single), env=ONE_THREAD)
    for name in ("diagnosis.json", "report.html"):
        assert (out / GOOD[0] / name).read_bytes() == (single / name).read_bytes(), name


@pytest.mark.parametrize(
    ("argv", "error"),
    [
        (["estimate", "{logs}", "--model", MODEL], "a batch of 3 logs needs --out DIR"),
        (
            ["alerts", "--offline", "{logs}", "--estimates", "e.mcap", "--out", "{tmp}"],
            "--estimates is for one log, not a batch of 3",
        ),
        (
            ["alerts", "--offline", "{logs}/field-01.mcap", "--out", "{tmp}"],
            "--out DIR is for a batch of logs",
        ),
        (
            ["diagnose", "{logs}", "--model", MODEL, "--jobs", "2", "--out", "{tmp}"],
            "--jobs is for one log",
        ),
        (
            ["estimate", "{tmp}", "--model", MODEL, "--out", "{tmp}/o"],
            "holds no *.mcap file",
        ),
        (
            [
                "alerts",
                "--offline",
                "{logs}",
                "--out",
                "{tmp}",
                "--scheduler",
                "x",
                "--workers",
                "2",
            ],
            "--workers sizes the local cluster",
        ),
    ],
)
def test_a_batch_refuses_what_is_for_one_log(
    argv: list[str],
    error: str,
    logs: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    filled = [a.format(logs=logs, tmp=tmp_path) for a in argv]
    assert main(filled) == 2
    assert error in capsys.readouterr().err


def estimates(scheduler: str, n_logs: int, tmp_path: Path) -> Batch:
    """``twin estimate`` over ``n_logs`` 10 s field logs on the 2 workers."""
    where = tmp_path / "logs"
    where.mkdir()
    logs = fleet_logs(where, n_logs)
    with Client(scheduler) as client:
        batch = estimate_batch(client, logs, tmp_path / "out")
    assert batch.failed == 0, batch.table()
    assert batch.workers == WORKERS
    return batch


def described(batch: Batch) -> str:
    return (
        f"{len(batch.rows)} logs on {batch.workers} workers: wall {batch.wall_s:.2f} s, "
        f"tasks' CPU {batch.cpu_s:.2f} s, workers in the tasks {100 * batch.busy:.0f} % "
        f"of the time"
    )


def test_a_few_logs_keep_both_workers_busy(scheduler: str, tmp_path: Path) -> None:
    """What the fleet costs beyond the tasks, on a machine that may be running other work
    (CI runs a test beside this one): the workers are in the tasks for at least 1/1.3 of
    the batch's wall time."""
    batch = estimates(scheduler, 4, tmp_path)
    assert batch.busy >= 1 / WALL_OVER_IDEAL, described(batch)


@pytest.mark.slow
def test_twenty_logs_on_two_workers_take_at_most_1_3x_half_their_cpu_time(
    scheduler: str, tmp_path: Path
) -> None:
    """On an idle machine (``make test-all`` runs one test at a time): 20 logs' wall time
    within 1.3x of their tasks' CPU time / 2."""
    batch = estimates(scheduler, 20, tmp_path)
    ideal = batch.cpu_s / WORKERS
    assert batch.wall_s <= WALL_OVER_IDEAL * ideal, described(batch)
