"""Fleet batch runs: one offline command (``twin estimate``, ``twin alerts --offline``,
``twin diagnose``) over many logs on a Dask cluster, one result per log and a summary.

The work on each log is the command's own single-log function (``Command.work``); Dask
only maps it over the logs, so a log's outputs are those of the single-log run. Each log
gets its own directory under ``--out`` (named after the log) holding what the command
writes there and what it prints (``stdout.txt``, ``stderr.txt``); ``summary.json`` beside
them has one row per log: ok or failed with the reason, the main figures and the CPU
seconds of its task. One log's failure is its row's, never the batch's.

The cluster is an existing scheduler (``--scheduler ADDRESS``: its workers must see the
logs and ``--out`` at the same paths) or a local one of ``--workers`` processes with one
thread each. Each task holds numpy's thread pools to one thread, so N workers on N cores
do not oversubscribe them.
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import importlib
import json
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twin.errors import EXPECTED_ERRORS, TwinError

if TYPE_CHECKING:
    from distributed import Client

# The suffix of the logs a directory gives.
LOG_SUFFIX = ".mcap"
SUMMARY = "summary.json"
STDOUT, STDERR = "stdout.txt", "stderr.txt"
# How long a client waits for a scheduler to answer, s.
CONNECT_TIMEOUT_S = 20.0

# A command's work on one log: prints what the command prints, writes what it writes and
# returns the figures of its summary row.
Work = Callable[[argparse.Namespace], Mapping[str, Any]]


class FleetError(TwinError):
    """A batch cannot run as asked (no log matches, no --out, no scheduler, no Dask)."""


@dataclass(frozen=True)
class Command:
    """How a command runs over many logs."""

    name: str  # the subcommand, for messages and the summary
    work: Work  # the single-log function, called once per log with that log's arguments
    log_arg: str  # the argument holding the log(s)
    out_name: str | None = None  # what ``--out`` becomes in a log's directory ("": itself)
    single_only: tuple[str, ...] = ()  # options that make sense for one log only
    fixed: Mapping[str, Any] = field(default_factory=dict)  # arguments set for every log


def is_batch(specs: Sequence[str]) -> bool:
    """More than one path, a directory or a glob pattern (that is not an existing file)."""
    if len(specs) != 1:
        return True
    path = Path(specs[0])
    return path.is_dir() or (glob.has_magic(specs[0]) and not path.exists())


def expand(specs: Sequence[str]) -> list[Path]:
    """The logs named by ``specs``, in order, each once: a directory gives its ``*.mcap``
    files, a glob pattern its matches (sorted), any other path itself (a missing file is
    kept: its row reports it). A directory or pattern that matches no log is an error."""
    logs: list[Path] = []
    for spec in specs:
        path = Path(spec)
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.suffix == LOG_SUFFIX and p.is_file())
            where = f"directory {spec} holds no *{LOG_SUFFIX} file"
        elif glob.has_magic(spec) and not path.exists():
            found = sorted(Path(p) for p in glob.glob(spec, recursive=True))
            where = f"pattern {spec!r} matches no file"
        else:
            found, where = [path], ""
        if not found:
            raise FleetError(where)
        logs += [p for p in found if p not in logs]
    return logs


def out_names(logs: Sequence[Path]) -> list[str]:
    """A directory name per log: its stem, with ``-2``, ``-3``... when stems repeat, so no
    log's outputs overwrite another's."""
    names: list[str] = []
    for log in logs:
        name, n = log.stem, 1
        while name in names:
            n += 1
            name = f"{log.stem}-{n}"
        names.append(name)
    return names


@dataclass(frozen=True)
class Row:
    """One log's result in the summary."""

    log: str
    out: str  # the log's directory
    status: str  # "ok" or "failed"
    reason: str  # why it failed ("" when ok)
    cpu_s: float  # CPU time of its task, s (0 when the task never ran)
    wall_s: float
    figures: Mapping[str, Any]


def _log_args(
    command: Command, args: argparse.Namespace, log: str, where: Path
) -> argparse.Namespace:
    given = vars(args) | dict(command.fixed) | {command.log_arg: log}
    if command.out_name is not None:
        given["out"] = str(where / command.out_name)
    return argparse.Namespace(**given)


def run_log(command: Command, args: argparse.Namespace, log: str, where: Path) -> Row:
    """The task: ``command.work`` on one log, its output captured into ``where``; any error
    becomes the row's reason."""
    from threadpoolctl import threadpool_limits

    where.mkdir(parents=True, exist_ok=True)
    c0, w0 = time.process_time(), time.perf_counter()
    figures: Mapping[str, Any] = {}
    reason = ""
    with (
        open(where / STDOUT, "w", encoding="utf-8") as out,
        open(where / STDERR, "w", encoding="utf-8") as err,
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        threadpool_limits(limits=1),
    ):
        try:
            figures = dict(command.work(_log_args(command, args, log, where)))
        except EXPECTED_ERRORS as e:
            reason = str(e)
        except Exception as e:  # a bug on one log must not lose the others
            reason = f"{type(e).__name__}: {e}"
        if reason:
            print(f"twin {command.name}: {log}: error: {reason}", file=sys.stderr)
    return Row(
        log,
        str(where),
        "failed" if reason else "ok",
        reason,
        time.process_time() - c0,
        time.perf_counter() - w0,
        figures,
    )


@dataclass(frozen=True)
class Batch:
    """A batch's rows (in the order of the logs) and its wall time, s."""

    command: str
    rows: tuple[Row, ...]
    wall_s: float
    workers: int

    @property
    def failed(self) -> int:
        return sum(r.status != "ok" for r in self.rows)

    @property
    def cpu_s(self) -> float:
        return sum(r.cpu_s for r in self.rows)

    @property
    def busy(self) -> float:
        """The share of the workers' time spent in the tasks (1: none idle, no overhead);
        unlike CPU time against wall time, other work on the machine slows both sides."""
        return sum(r.wall_s for r in self.rows) / (self.workers * self.wall_s)

    def to_dict(self) -> dict[str, Any]:
        return {
            "command": self.command,
            "logs": len(self.rows),
            "failed": self.failed,
            "workers": self.workers,
            "wall_s": self.wall_s,
            "cpu_s": self.cpu_s,
            "busy": self.busy,
            "rows": [asdict(r) for r in self.rows],
        }

    def table(self) -> str:
        """The summary as a text table: log, status, each figure, CPU s, reason."""
        keys = list(dict.fromkeys(k for r in self.rows for k in r.figures))
        header = ["log", "status", *keys, "cpu_s", "reason"]
        body = [
            [r.log, r.status, *(_cell(r.figures.get(k)) for k in keys), f"{r.cpu_s:.2f}", r.reason]
            for r in self.rows
        ]
        widths = [max(len(line[i]) for line in [header, *body]) for i in range(len(header))]
        lines = [
            "  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True))
            for line in [header, *body]
        ]
        return "\n".join(line.rstrip() for line in lines)


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def run_batch(
    client: Client,
    command: Command,
    args: argparse.Namespace,
    logs: Sequence[Path],
    out: Path,
) -> Batch:
    """``command`` over ``logs`` on ``client``'s cluster, each log's outputs in its own
    directory under ``out``. A task that dies (its worker lost) is a failed row too."""
    from distributed import as_completed

    wheres = [out / name for name in out_names(logs)]
    # each worker imports the command once, before the clock starts: what a batch costs
    # per log is then its tasks' own time
    module = command.work.__module__
    try:
        client.run(importlib.import_module, module)
    except Exception as err:
        raise FleetError(f"the Dask workers cannot import {module}: {err}") from err
    w0 = time.perf_counter()
    futures = [
        client.submit(run_log, command, args, str(log), where, key=f"{command.name}-{where.name}")
        for log, where in zip(logs, wheres, strict=True)
    ]
    index = {f.key: i for i, f in enumerate(futures)}
    rows: list[Row | None] = [None] * len(futures)
    for future in as_completed(futures):
        i = index[future.key]
        try:
            rows[i] = future.result()
        except Exception as e:  # the task's own errors are in its row; this is the cluster's
            reason = f"{type(e).__name__}: {e}"
            rows[i] = Row(str(logs[i]), str(wheres[i]), "failed", reason, 0.0, 0.0, {})
    wall = time.perf_counter() - w0
    workers = len(client.nthreads())
    return Batch(command.name, tuple(r for r in rows if r is not None), wall, workers)


@contextlib.contextmanager
def connect(scheduler: str | None, workers: int | None) -> Iterator[Client]:
    """A client of the scheduler at ``scheduler``, else of a local cluster of ``workers``
    processes (default: one per core), one thread each, on loopback, no dashboard."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as err:
        raise FleetError(
            f"a batch of logs runs on Dask: pip install 'drill-twin[scale]' ({err})"
        ) from err
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except OSError as err:
            raise FleetError(f"no Dask scheduler answers at {scheduler}: {err}") from err
        with client:
            yield client
        return
    with (
        LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def dispatch(command: Command, args: argparse.Namespace) -> int:
    """The command on its one log exactly as without Dask, or its batch over many logs."""
    specs = getattr(args, command.log_arg)
    if is_batch(specs):
        return run_command(command, args)
    command.work(argparse.Namespace(**(vars(args) | {command.log_arg: specs[0]})))
    return 0


def run_command(command: Command, args: argparse.Namespace) -> int:
    """The command's batch: check the options, run it, write ``summary.json``, print the
    table; non-zero when any log failed (saying how many)."""
    logs = expand(getattr(args, command.log_arg))
    if not args.out:
        raise FleetError(f"a batch of {len(logs)} logs needs --out DIR for its outputs")
    for name in command.single_only:
        if getattr(args, name) is not None:
            flag = "--" + name.replace("_", "-")
            raise FleetError(f"{flag} is for one log, not a batch of {len(logs)}")
    if args.scheduler is not None and args.workers is not None:
        raise FleetError("--workers sizes the local cluster: the scheduler has its own workers")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise FleetError(f"--out {out}: a batch writes a directory, and this is a file")
    out.mkdir(parents=True, exist_ok=True)
    with connect(args.scheduler, args.workers) as client:
        batch = run_batch(client, command, args, logs, out.resolve())
    (out / SUMMARY).write_text(json.dumps(batch.to_dict(), indent=1) + "\n", encoding="utf-8")
    print(batch.table())
    print(f"wrote {out / SUMMARY}")
    if batch.failed:
        print(
            f"twin {command.name}: {batch.failed} of {len(logs)} logs failed (see {out / SUMMARY})",
            file=sys.stderr,
        )
        return 1
    return 0
