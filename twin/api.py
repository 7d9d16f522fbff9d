"""The Python API for a notebook: the calls the ``twin`` commands make, re-exported by
``twin`` (``import twin; twin.estimate(...)``), and ``to_dataframe`` for pandas.

Each function is the library call its command runs (``twin simulate``, ``twin estimate``,
``twin alerts --offline``, ``twin diagnose``), so a notebook gets what the command prints
and writes. Quantities are SI unless the name says otherwise (``srpm_rpm``: rev/min, as a
rig states its set point and as the messages carry speeds). What a file lost goes to
``say`` (stderr by default), as the commands report it; bad input raises the project's
errors (``twin.errors.EXPECTED_ERRORS``), never anything else on purpose.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

# `import twin` imports this module: what the calls need is imported when they run.
if TYPE_CHECKING:
    import pandas as pd

    from replay.checked import CheckedLog
    from replay.mcaplog import Log
    from replay.tables import Table
    from twin.alerts.node import AlertSettings
    from twin.estimate.offline import Run
    from twin.physics.model import Model
    from twin.rig import LumpedChain
    from twin.sim.simulator import SimResult

PathLike = str | Path
Say = Callable[[str], None]


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def load_rig(path: PathLike) -> LumpedChain:
    """The rig YAML at ``path`` (schema ``rig``), validated and lumped into the chain the
    simulator and the filter run on: inertias (kg·m²), stiffnesses (N·m/rad), damping
    (N·m·s/rad), node depths (m), bit radius (m)."""
    from twin.rig import load_rig as load

    return load(path)


def load_model(path: PathLike) -> Model:
    """The model YAML at ``path`` (schema ``model``): the bit-rock law and the effects."""
    from twin.physics.model import load_model as load

    return load(path)


def _rig(rig: LumpedChain | PathLike) -> LumpedChain:
    from twin.rig import LumpedChain

    return rig if isinstance(rig, LumpedChain) else load_rig(rig)


def _model(model: Model | PathLike) -> Model:
    from twin.physics.model import Model

    return model if isinstance(model, Model) else load_model(model)


def simulate(
    rig: LumpedChain | PathLike,
    model: Model | PathLike,
    srpm_rpm: float,
    wob_n: float,
    *,
    duration_s: float = 60.0,
    dt_s: float = 0.005,
    start: str = "rest",
    out: PathLike | None = None,
) -> SimResult:
    """``twin simulate``: one run at a constant surface speed set point.

    Args:
        rig: a chain (``load_rig``) or the path of a rig YAML.
        model: a model (``load_model``) or the path of a model YAML.
        srpm_rpm: surface speed set point, rev/min (from rest the top ramps up over 10 s).
        wob_n: weight on bit, N.
        duration_s: length of the run, s.
        dt_s: time step, s.
        start: ``rest`` or ``steady`` (the steady rotation at the set point).
        out: when given, the run is also written there as an MCAP log (ideal sensors).

    Returns:
        The ``twin.sim.simulator.SimResult``: channels sampled at ``t_s`` (s), speeds in
        rad/s, torques in N·m, WOB in N, ``stick`` a boolean per sample.
    """
    from twin.sim.simulator import Drive
    from twin.sim.simulator import simulate as run

    chain, mdl = _rig(rig), _model(model)
    res = run(
        chain, mdl, Drive.constant(srpm_rpm, wob_n), duration_s=duration_s, dt_s=dt_s, start=start
    )
    if out is not None:
        from twin.generator import write_simulation

        write_simulation(out, chain, mdl, res)
    return res


def read_log(path: PathLike) -> CheckedLog:
    """The MCAP log at ``path`` as every offline command reads it (``replay.checked``):
    tolerantly (a truncated or damaged file yields what it holds), each message validated.

    Returns:
        The ``CheckedLog``: ``entries`` (the accepted messages in record-time order),
        ``counts`` (accepted and refused per topic and reason), ``t0_ns`` (the log's
        start, ns since the epoch), ``report_lines()`` (what the file lost, empty for a
        clean file) and ``log`` (the file's records and metadata).
    """
    from replay.checked import open_checked

    return open_checked(path)


@dataclass(frozen=True)
class Estimates:
    """What ``estimate`` returns; ``to_dataframe(est, "bit_state")`` (or
    ``"bit_state_smoothed"``) tabulates the messages ``--out`` would write."""

    run: Run  # twin.estimate.offline.Run: estimates, smoothed, counters, gaps
    scores: Mapping[str, Any] | None  # what `twin estimate --score` prints
    model: str  # the model's name, as the messages carry it

    def topic_table(self, topic: str) -> Table:
        from replay.tables import ExportError, table
        from replay.topics import BIT_STATE, BIT_STATE_SMOOTHED
        from twin.estimate.offline import run_messages

        ours = (BIT_STATE.name, BIT_STATE_SMOOTHED.name)
        if topic not in ours:
            raise ExportError(f"an estimate holds {' and '.join(ours)}, not {topic!r}")
        messages = run_messages(self.run.estimates, self.run.smoothed, self.model)
        rows = [fields for t, fields in messages if t == topic]
        if not rows:
            raise ExportError(f"the estimate holds no {topic} message")
        return table(topic, rows, self.run.log_t0_ns)


def estimate(
    log: PathLike,
    model: Model | PathLike,
    *,
    rig: LumpedChain | PathLike | None = None,
    downhole: bool = True,
    wob_n: float | None = None,
    dt_s: float | None = None,
    element_length_m: float | None = None,
    downhole_clock_offset_s: float | None = None,
    out: PathLike | None = None,
    score: bool = False,
    score_skip_s: float | None = None,
    say: Say = _stderr,
) -> Estimates:
    """``twin estimate``: the twin's filter and smoother over the log at ``log``.

    Args:
        log: the MCAP log (surface, and downhole when it has one).
        model: a model or the path of a model YAML.
        rig: a chain or a rig YAML path (default: the log's rig record).
        downhole: fuse the downhole stream (False: surface only, ``--no-downhole``).
        wob_n: WOB, N, when no stream carries it.
        dt_s: filter step, s (default 0.01).
        element_length_m: the filter's lumping, m (default 400).
        downhole_clock_offset_s: downhole clock minus surface clock, s (default: the log's
            scenario record, else measured from the log).
        out: when given, an MCAP file for ``bit_state`` and ``bit_state_smoothed``.
        score: also score against the log's truth (or the withheld downhole stream).
        score_skip_s: the start-up every score leaves out, s (default 10).
        say: where what the file lost and the downhole clock are told.

    Returns:
        ``Estimates``: the run, the scores (None without ``score``) and the model's name.
    """
    from twin.estimate.config import FilterConfig
    from twin.estimate.offline import estimate_file

    mdl = _model(model)
    given = {"dt_s": dt_s, "element_length_m": element_length_m}
    config = FilterConfig(
        use_downhole=downhole,
        wob_default_n=wob_n,
        **{k: v for k, v in given.items() if v is not None},  # else the filter's defaults
    )
    run, scores = estimate_file(
        log,
        mdl,
        chain=None if rig is None else _rig(rig),
        config=config,
        out=out,
        with_score=score,
        **({} if score_skip_s is None else {"score_skip_s": score_skip_s}),
        downhole_clock_offset_s=downhole_clock_offset_s,
        say=say,
    )
    return Estimates(run, scores, mdl.name)


def alerts(
    log: PathLike,
    *,
    estimates: PathLike | None = None,
    rig: LumpedChain | PathLike | None = None,
    stability_map: PathLike | None = None,
    settings: AlertSettings | None = None,
    say: Say = _stderr,
) -> list[dict[str, Any]]:
    """``twin alerts --offline``: the alert node over the log at ``log``.

    Args:
        log: the MCAP log (surface and/or downhole).
        estimates: an estimates log (``estimate(..., out=PATH)``) whose ``bit_state`` the
            node watches too.
        rig: a chain or a rig YAML path for the bit radius, m (default: the log's rig record).
        stability_map: a ``twin map --out`` file, for advice on where to move.
        settings: ``twin.alerts.node.AlertSettings`` (default: the command's defaults).
        say: where what the files lost is told.

    Returns:
        One record per alert instance, as ``--json`` prints them (``twin.alerts.offline``):
        ``kind``, ``id``, ``t_raise_s`` and ``t_clear_s`` (s from the log's start),
        ``severity``, ``ss_pct``, ``convention``, ``evidence``.
    """
    from twin.alerts.node import AlertSettings, NodeConfig
    from twin.alerts.offline import run_offline
    from twin.alerts.stickslip import load_map

    config = NodeConfig(
        settings or AlertSettings(),
        None if rig is None else _rig(rig).bit_radius_m,
        None if stability_map is None else load_map(stability_map),
    )
    result = run_offline(log, config, estimates)
    for checked in result.logs:
        for line in checked.report_lines():
            say(line)
    return result.records


def diagnose(
    log: PathLike,
    model: PathLike,
    *,
    rig: PathLike | None = None,
    window: tuple[float, float] | str | None = None,
    ladder: bool = False,
    residual: str | None = None,
    effects: Sequence[str] | None = None,
    dt_s: float | None = None,
    jobs: int | None = None,
    out: PathLike | None = None,
    units: str = "si",
    progress: bool = False,
    say: Say = _stderr,
) -> dict[str, Any]:
    """``twin diagnose``: compare the model with the log, show where it fails, find the
    missing effect.

    Args:
        log: the MCAP log.
        model: the path of the model YAML.
        rig: the path of a rig YAML (default: the log's rig record).
        window: the analysis window, (start, end) in s of log time, or the command's
            ``"S:E"`` with either side empty (default: all of it).
        ladder: add the best suggestions one by one while the error falls.
        residual: ``"arx"`` to also fit a non-physical residual model.
        effects: the candidate effects (default: every registered effect not in the model).
        dt_s: simulation step, s (default: from the log's sample interval).
        jobs: processes fitting candidates in parallel (default: up to 2).
        out: when given, a directory for ``diagnosis.json`` and ``report.html``.
        units: the units of the report's plots, ``si`` or ``field`` (rpm, kft·lbf, klbf).
        progress: show progress bars on stderr (a terminal only).
        say: where what the file lost is told.

    Returns:
        The report (what ``diagnosis.json`` holds): ``verdict``, ``suggestions`` (effect,
        channel, RMSE before and after, fitted parameters), ``ladder`` when asked for, and
        ``damage`` (what the file lost, ``{}`` for a clean one).
    """
    from twin.diagnose.diagnosis import run_diagnosis
    from twin.diagnose.report import write_report
    from twin.diagnose.setup import load_case

    if isinstance(window, tuple):  # load_case reads the command's S:E; repr keeps every digit
        window = f"{window[0]!r}:{window[1]!r}"
    case = load_case(str(log), str(model), None if rig is None else str(rig), window, dt_s, say)
    dg = run_diagnosis(
        case.meas,
        case.chain,
        case.model,
        case.windows,
        case.dt_s,
        with_ladder=ladder,
        residual=residual,
        include=None if effects is None else list(effects),
        jobs=jobs,
        progress=progress,
    )
    data = dg.to_dict()
    data["damage"] = case.meas.damage  # what the file lost and refused ({} when clean)
    if out is not None:
        where = Path(out)
        where.mkdir(parents=True, exist_ok=True)
        (where / "diagnosis.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
        write_report(dg, data, where / "report.html", units)
    return data


def _table(source: PathLike | Log | CheckedLog | Estimates, topic: str) -> Table:
    from replay.checked import CheckedLog, check_log, open_checked
    from replay.mcaplog import Log
    from replay.tables import log_table

    if isinstance(source, Estimates):
        return source.topic_table(topic)
    if isinstance(source, CheckedLog):
        checked = source
    elif isinstance(source, Log):
        checked = check_log(source)
    else:
        checked = open_checked(source)
    return log_table(checked, topic, "to tabulate")


def to_dataframe(source: PathLike | Log | CheckedLog | Estimates, topic: str) -> pd.DataFrame:
    """One topic's accepted messages as a pandas DataFrame (needs the ``notebook`` extra).

    Args:
        source: an MCAP log's path, a log (``read_log``) or an estimate (``estimate``).
        topic: ``surface``, ``downhole``, ``truth``, ``bit_state``, ``bit_state_smoothed``,
            ``alert`` or ``health``.

    Returns:
        One row per message, indexed by its time (``time``: ``t_ns`` as a UTC datetime);
        the columns are ``t_ns`` (int, ns since the epoch), ``t_s`` (s from the log's
        start) and one per field in the message's units (``replay.tables``: a nested
        object gives one column per leaf, ``innovation.nis``); ``df.attrs["units"]`` maps
        each column that has a unit to it (``bit_rpm``: ``rpm``, ``tob_nm``: ``N * m``).
    """
    from replay.tables import T_NS, require_module

    pandas = require_module("pandas", "twin.to_dataframe")
    tab = _table(source, topic)
    index = pandas.to_datetime(list(tab.columns[T_NS]), unit="ns", utc=True)
    frame = pandas.DataFrame(
        {name: list(values) for name, values in tab.columns.items()},
        index=pandas.DatetimeIndex(index, name="time"),
    )
    frame.attrs["units"] = dict(tab.units)
    return frame
