"""Bad input at the edges, each run as a real ``twin`` subprocess: a rig or model file out of
physics, flags out of range, a CSV that is empty, ragged, out of range or in the wrong time
unit. Each row records the exit code, the first line of the message and what was written."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from replay.mcaplog import read_log
from twin.data import model_path, rig_path

TIMEOUT_S = 120.0
RIG = rig_path("field-5200m").read_text(encoding="utf-8")
MODEL = model_path("field-model1").read_text(encoding="utf-8")
CSV_MAP = """\
time: {column: t, unit: s}
surface.rpm: {column: SRPM, unit: rpm}
surface.torque: {column: STOR, unit: kft.lbf}
"""


def _stick_slip_rows(t_scale: float = 1.0, n: int = 2000) -> list[str]:
    """n rows at 100 Hz of a top speed in stick-slip (period 4 s) and a torque in kft.lbf."""
    t = np.arange(n) * 0.01
    rpm = 120.0 * (1.0 - np.cos(2 * np.pi * t / 4.0))
    return [f"{a * t_scale:.6g},{b:.5g},{10 + b / 100:.5g}" for a, b in zip(t, rpm, strict=True)]


@dataclass(frozen=True)
class Case:
    fault: str
    files: dict[str, str]  # name -> text, written to the test directory
    args: tuple[str, ...]  # after ``python -m twin``; {d} is the test directory
    code: int  # expected exit code
    message: str  # expected in the first line of the message


def _sim(rig: str = "rig.yaml", model: str = "model.yaml", *flags: str) -> tuple[str, ...]:
    return (
        "simulate",
        "{d}/" + rig,
        "--model",
        "{d}/" + model,
        "--out",
        "{d}/out.mcap",
        *(flags or ("--srpm", "100", "--wob", "1e5", "--duration", "2")),
    )


def _csv(name: str = "log.csv") -> tuple[str, ...]:
    rig = str(rig_path("field-5200m"))
    return (
        "import",
        "csv",
        "{d}/" + name,
        "--columns",
        "{d}/map.yaml",
        "--rig",
        rig,
        "--out",
        "{d}/out.mcap",
    )


def _rig_case(fault: str, old: str, new: str, message: str) -> Case:
    """``twin simulate`` of the field rig with ``old`` replaced by ``new``: refused."""
    assert old in RIG
    return Case(fault, {"rig.yaml": RIG.replace(old, new), "model.yaml": MODEL}, _sim(), 2, message)


HEADER = "t,SRPM,STOR"
CASES = [
    _rig_case("rig file with id: .nan", "id: 0.119", "id: .nan", "string[0].id = nan: must be"),
    _rig_case(
        "rig file with length: .inf", "length: 4733.6", "length: .inf", "string[0].length = inf"
    ),
    _rig_case("rig file with od in mm", "od: 0.140, id: 0.119", "od: 140, id: 119", "od = 140"),
    _rig_case(
        "rig file without top_drive", "top_drive: {inertia: 1000.0}\n", "", "top_drive = None"
    ),
    Case(
        "model with mu_static: 1e300",
        {
            "rig.yaml": RIG,
            "model.yaml": "name: m\nbit_rock: {law: coulomb, params: {mu_static: 1e300}}\n",
        },
        _sim(),
        2,
        "coulomb.mu_static = 1e+300 is outside (0 .. 2]",
    ),
    Case(
        "model with sensor delay_s: 1e6",
        {
            "rig.yaml": RIG,
            "model.yaml": MODEL.replace(
                "effects: []", "effects: [{name: sensor_delay, params: {delay_s: 1e6}}]"
            ),
        },
        _sim(),
        2,
        "sensor_delay.delay_s = 1e+06 is outside [0 .. 60]",
    ),
    Case(
        "twin generate --duration 1e9",
        {},
        ("generate", "field", "--out", "{d}/out.mcap", "--duration", "1e9"),
        2,
        "argument --duration: 1e9 is outside (0 ..",
    ),
    Case(
        "twin simulate --srpm 1e6",
        {"rig.yaml": RIG, "model.yaml": MODEL},
        _sim("rig.yaml", "model.yaml", "--srpm", "1e6", "--wob", "1e5"),
        2,
        "argument --srpm: 1e6 is outside [-1000 .. 1000] rpm",
    ),
    Case(
        "twin simulate --dt 10 --duration 5",
        {"rig.yaml": RIG, "model.yaml": MODEL},
        _sim(
            "rig.yaml",
            "model.yaml",
            "--srpm",
            "100",
            "--wob",
            "1e5",
            "--dt",
            "10",
            "--duration",
            "5",
        ),
        2,
        "argument --dt: 10 is outside (0 .. 1] s",
    ),
    Case(
        "header-only CSV",
        {"log.csv": HEADER + "\n", "map.yaml": CSV_MAP},
        _csv(),
        2,
        "no sample to write",
    ),
    Case(
        "ragged CSV rows",
        {
            "log.csv": "\n".join([HEADER, "0,100,10", "0.01,101", "0.02,102,10,7", "0.03,103,10"])
            + "\n",
            "map.yaml": CSV_MAP,
        },
        _csv(),
        0,
        "1 rows refused: too few fields",
    ),
    Case(
        "torque 1356x too large (N·m declared kft.lbf)",
        {
            "log.csv": "\n".join([HEADER] + [f"{i * 0.01:.2f},100,13558" for i in range(50)])
            + "\n",
            "map.yaml": CSV_MAP,
        },
        _csv(),
        2,
        "surface.torque_nm = 1.83822e+07 is outside -200000 .. 200000 N * m",
    ),
    Case(
        "CSV time in ms declared as s",
        {"log.csv": "\n".join([HEADER, *_stick_slip_rows(1000.0)]) + "\n", "map.yaml": CSV_MAP},
        _csv(),
        0,
        "time column 't' declared in s",
    ),
]


def _first_line(text: str, needle: str) -> str:
    """The line that carries the message: the first one naming an error or a warning, else
    the one with ``needle``."""
    lines = text.splitlines()
    flagged = [ln for ln in lines if "error:" in ln or "warning:" in ln]
    return next(
        (ln for ln in flagged if needle in ln), next((ln for ln in lines if needle in ln), "")
    )


def _written(out: Path) -> str:
    if not out.exists():
        return "nothing"
    counts = read_log(out).counts()
    return ", ".join(f"{n} {t}" for t, n in counts.items() if n) or "an empty log"


@pytest.mark.parametrize("case", CASES, ids=[c.fault for c in CASES])
def test_bad_input_is_refused_or_reported(
    case: Case, tmp_path: Path, fault_row: Callable[..., None], twin_any: Callable[..., Any]
) -> None:
    for name, text in case.files.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    args = [a.format(d=tmp_path) for a in case.args]
    done = twin_any(*args, timeout_s=TIMEOUT_S)
    output = done.stdout + done.stderr
    assert "Traceback" not in output, output
    assert done.returncode == case.code, output
    line = _first_line(output, case.message)
    assert case.message in line, output
    written = _written(tmp_path / "out.mcap")
    if case.code != 0:
        assert written == "nothing"
    else:
        assert written != "nothing"
    fault_row(
        case.fault,
        f"written: {written}",
        f"exit {done.returncode}: {line.replace(f'{tmp_path}/', '').strip()[:200]}",
        "nothing written" if written == "nothing" else "the valid rows kept",
    )
