"""CSV and UFRJ importers: units, multi-rate streams, counted rejects, flagged glitches."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from replay import ImporterError
from replay.importers import field_unit, parse_t0
from replay.importers.csvfile import import_csv
from replay.importers.ufrj import import_ufrj, load_channels, spike_mask
from replay.mcaplog import read_log
from twin.cli import main
from twin.data import rig_path
from twin.rig import rig_metadata

KFT_LBF_NM = 1355.8179483314004
KLBF_N = 4448.2216152605

MAP = """\
time: {column: t, unit: ms}
surface.rpm: {column: SRPM, unit: rpm}
surface.torque: {column: STOR, unit: kft.lbf}
surface.wob: {column: SWOB, unit: klbf}
surface.bit_depth: {column: DEPTH, unit: ft}
downhole.rpm: {column: DRPM, unit: rad/s}
downhole.torque_nm: {column: DTOR, unit: kN.m}
truth.bit_rpm: {column: BIT, unit: rpm}
"""

# Surface every 2nd row, downhole every row, truth every 4th row; then the defects.
ROWS = [
    "t,SRPM,STOR,SWOB,DEPTH,DRPM,DTOR,BIT",
    "0,120,10,55,1000,12.566370614359172,9.9,120",
    "20,,,,,12.0,9.8,",
    "40,121,10.5,55,1000,11.0,9.7,",
    "60,,,,,10.0,9.6,",
    "80,119,11,56,1000.1,9.0,9.5,90",
    "100,,,,,,,",  # no sample at all
    "120,118,x,56,1000.2,8.0,9.4,",  # bad surface cell -> that sample is refused
    "140,,,,,7.0,nan,",  # NaN -> non_finite
    "110,,,,,6.0,9.2,",  # downhole goes back in time
    "160,117,11,-1,1000.3,6.0,9.1,80",  # negative WOB -> impossible
    "160,,,,,6.0,9.0,",  # downhole duplicate time
    ",,,,,5.0,9.0,",  # no time
    "200,116,11,56,1000.4,,,",
]


@pytest.fixture
def csv_files(tmp_path: Path) -> tuple[Path, Path]:
    data = tmp_path / "log.csv"
    data.write_text("\n".join(ROWS) + "\n", encoding="utf-8")
    cmap = tmp_path / "map.yaml"
    cmap.write_text(MAP, encoding="utf-8")
    return data, cmap


def test_field_units_come_from_the_names() -> None:
    assert field_unit("rpm") == "rpm"
    assert field_unit("bit_rpm") == "rpm"
    assert field_unit("torque_nm") == "N * m"
    assert field_unit("wob_n") == "N"
    assert field_unit("bit_depth_m") == "m"
    assert field_unit("rop_m_h") == "m / hour"
    assert field_unit("acc_axial_m_s2") == "m / s ** 2"
    assert field_unit("stick") is None


def test_csv_import_converts_units_and_counts_every_row(
    tmp_path: Path, csv_files: tuple[Path, Path]
) -> None:
    data, cmap = csv_files
    out = tmp_path / "log.mcap"
    summary = import_csv(
        data,
        cmap,
        rig_metadata(rig_path("field-5200m")),
        out,
        t0_ns=parse_t0("2024-01-01T00:00:00Z"),
    )
    assert summary.written == {"surface": 4, "downhole": 7, "truth": 3}
    assert summary.rejected["surface"] == {"bad_cell": 1, "impossible": 1}
    assert summary.rejected["downhole"] == {
        "non_finite": 1,
        "backwards": 1,
        "duplicate": 1,
        "bad_time": 1,
    }
    assert summary.rejected["truth"] == {}
    assert summary.empty_rows == 1
    text = summary.text()
    assert "surface: 4 written, 2 rejected (bad_cell 1, impossible 1)" in text
    assert "1 rows without any sample" in text
    log = read_log(out)
    assert log.metadata["rig"]["name"] == "field-5200m"
    assert "STOR" in log.metadata["import"]["columns"]
    surf = [json.loads(m.data) for m in log.of_topic("surface")]
    t0 = 1_704_067_200_000_000_000
    assert [s["t_ns"] - t0 for s in surf] == [0, 40_000_000, 80_000_000, 200_000_000]
    first = surf[0]
    assert first["rpm"] == 120.0
    assert math.isclose(first["torque_nm"], 10 * KFT_LBF_NM, rel_tol=1e-9)
    assert math.isclose(first["wob_n"], 55 * KLBF_N, rel_tol=1e-9)
    assert math.isclose(first["bit_depth_m"], 304.8, rel_tol=1e-12)
    assert first["rop_m_h"] is None  # not mapped: required, not measured
    down = [json.loads(m.data) for m in log.of_topic("downhole")]
    assert math.isclose(down[0]["rpm"], 120.0, rel_tol=1e-12)
    assert down[0]["torque_nm"] == 9900.0
    assert down[0]["wob_n"] is None
    truth = [json.loads(m.data) for m in log.of_topic("truth")]
    assert [t["bit_rpm"] for t in truth] == [120.0, 90.0, 80.0]
    assert all(t["effects"] == [] for t in truth)


@pytest.mark.parametrize(
    ("map_text", "message"),
    [
        ("surface.rpm: {column: SRPM, unit: rpm}\n", "'time' is a required property"),
        (MAP + "surface.speed: {column: SRPM, unit: rpm}\n", "surface has no field 'speed'"),
        (MAP + "kelly.rpm: {column: SRPM, unit: rpm}\n", "must be topic.field"),
        (MAP.replace("unit: kft.lbf", "unit: furlong"), "surface.torque.unit"),
        (MAP.replace("unit: kft.lbf", "unit: rpm"), "cannot convert unit"),
        (MAP.replace("column: DTOR", "column: NOPE"), "NOPE"),
    ],
)
def test_bad_column_maps_are_clear_errors(
    tmp_path: Path, csv_files: tuple[Path, Path], map_text: str, message: str
) -> None:
    data, cmap = csv_files
    cmap.write_text(map_text, encoding="utf-8")
    with pytest.raises(ImporterError, match=message):
        import_csv(data, cmap, rig_metadata(rig_path("field-5200m")), tmp_path / "o.mcap")


def test_csv_import_cli(
    tmp_path: Path, csv_files: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    data, cmap = csv_files
    out = tmp_path / "cli.mcap"
    rc = main(
        [
            "import",
            "csv",
            str(data),
            "--columns",
            str(cmap),
            "--rig",
            str(rig_path("field-5200m")),
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    assert "downhole: 7 written" in capsys.readouterr().out
    rc = main(
        [
            "import",
            "csv",
            str(data),
            "--columns",
            str(tmp_path / "none.yaml"),
            "--rig",
            str(rig_path("field-5200m")),
            "--out",
            str(out),
        ]
    )
    assert rc == 2
    assert "cannot read the column map" in capsys.readouterr().err


def test_spike_mask_flags_only_short_negative_runs() -> None:
    t = np.arange(1000) * 1e-3
    top = np.full(1000, 75.0)
    top[100:110] = -50.0  # 10 ms spike
    top[500:700] = -1.0  # 200 ms of real backward motion: not a glitch
    mask = spike_mask(top, t, max_spike_s=0.1)
    assert mask[100:110].all() and mask.sum() == 10


def test_ufrj_import_keeps_and_flags_the_glitches(tmp_path: Path, ufrj_mat: Path) -> None:
    out = tmp_path / "ufrj.mcap"
    summary = import_ufrj(ufrj_mat, out, t0_ns=0)
    ch = load_channels(ufrj_mat)
    n = ch["t_s"].size
    assert n == 59000
    assert summary.written == {"surface": n, "downhole": n}
    assert all(not r for r in summary.rejected.values())
    spikes = summary.flagged["surface"]["spike"]
    assert 1500 <= spikes <= 2000  # the README counts about 1,800 glitch samples
    assert f"surface: {n} written (flagged: spike {spikes}), 0 rejected" in summary.text()
    log = read_log(out)
    surf = [json.loads(m.data) for m in log.of_topic("surface")]
    flagged = [s for s in surf if s.get("flags") == ["spike"]]
    assert len(flagged) == spikes
    assert min(s["rpm"] for s in flagged) < -200  # kept as recorded, not clipped
    assert all(s["rpm"] >= 0 for s in surf if "flags" not in s)
    down = [json.loads(m.data) for m in log.of_topic("downhole")]
    assert down[1000]["t_ns"] == 1_000_000_000
    assert math.isclose(down[1000]["torque_nm"], float(ch["tob_nm"][1000]))
    assert log.metadata["import"]["importer"] == "ufrj"


@pytest.mark.parametrize("rows", [ROWS[:1], [ROWS[0], "20,,,,,,,", "40,,,,,x,y,z"]])
def test_an_import_that_writes_nothing_is_an_error_and_leaves_no_file(
    tmp_path: Path, csv_files: tuple[Path, Path], rows: list[str]
) -> None:
    data, cmap = csv_files
    data.write_text("\n".join(rows) + "\n", encoding="utf-8")
    out = tmp_path / "o.mcap"
    with pytest.raises(ImporterError, match=r"log\.csv: no sample to write, .*o\.mcap not kept"):
        import_csv(data, cmap, rig_metadata(rig_path("field-5200m")), out)
    assert not out.exists()


def test_the_import_command_exits_non_zero_on_an_empty_csv(
    tmp_path: Path, csv_files: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    data, cmap = csv_files
    data.write_text(ROWS[0] + "\n", encoding="utf-8")
    out = tmp_path / "o.mcap"
    rig = str(rig_path("field-5200m"))
    assert (
        main(["import", "csv", str(data), "--columns", str(cmap), "--rig", rig, "--out", str(out)])
        == 2
    )
    assert "twin import: error: " in capsys.readouterr().err
    assert not out.exists()


def stick_slip_csv(path: Path, t_scale: float, torque_factor: float = 1.0) -> None:
    """40 s at 100 Hz of a bit speed in stick-slip (period 4 s, 0 .. 240 rpm) and its
    torque (kN·m), the time column written as t_scale times seconds."""
    t = np.arange(0.0, 40.0, 0.01)
    rpm = 120.0 * (1.0 - np.cos(2 * np.pi * t / 4.0))
    torque = torque_factor * (10.0 + 2.0 * np.sin(2 * np.pi * t / 4.0))
    lines = ["t,DRPM,DTOR"] + [
        f"{a * t_scale:.6g},{b:.6g},{c:.6g}" for a, b, c in zip(t, rpm, torque, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _import(tmp_path: Path, data: Path, time_unit: str = "s") -> object:
    cmap = tmp_path / "map.yaml"
    cmap.write_text(
        f"time: {{column: t, unit: {time_unit}}}\n"
        "downhole.rpm: {column: DRPM, unit: rpm}\n"
        "downhole.torque: {column: DTOR, unit: kN.m}\n",
        encoding="utf-8",
    )
    return import_csv(data, cmap, rig_metadata(rig_path("field-5200m")), tmp_path / "o.mcap")


def test_ragged_rows_are_refused_whole_and_counted_with_their_first_line(
    tmp_path: Path, csv_files: tuple[Path, Path]
) -> None:
    data, cmap = csv_files
    rows = [*ROWS[:6], "100,120,10", "120,118,11,56,1000.2,8.0,9.4,,7,7", "130,118,11,56,1000.2"]
    data.write_text("\n".join(rows) + "\n", encoding="utf-8")
    summary = import_csv(data, cmap, rig_metadata(rig_path("field-5200m")), tmp_path / "o.mcap")
    assert summary.bad_rows == {"too few fields": 2, "too many fields": 1}
    assert summary.written == {"surface": 3, "downhole": 5, "truth": 2}  # rows 1-5 only
    text = summary.text()
    assert "2 rows refused: too few fields" in text
    assert "too few fields, first: line 7: 3 fields, header 8" in text
    assert "too many fields, first: line 8: 10 fields, header 8" in text


def test_a_torque_beyond_its_plausible_range_is_refused_naming_value_and_range(
    tmp_path: Path,
) -> None:
    data = tmp_path / "log.csv"
    stick_slip_csv(data, 1.0)
    text = data.read_text().splitlines()
    text[5] = "0.04,1.2,13560"  # kN·m written as N·m: 1e3 too large
    data.write_text("\n".join(text) + "\n")
    summary = _import(tmp_path, data)
    assert summary.rejected["downhole"] == {"out_of_range": 1}
    assert summary.written["downhole"] == 3999
    assert (
        "out_of_range, first: downhole.torque_nm = 1.356e+07 is outside -200000 .. 200000 N * m"
        in summary.text()
    )


@pytest.mark.parametrize(
    ("t_scale", "unit", "likely"), [(1000.0, "s", "ms"), (1e6, "s", "us"), (1.0, "ms", "s")]
)
def test_a_time_column_in_the_wrong_unit_is_flagged_with_the_evidence(
    tmp_path: Path, t_scale: float, unit: str, likely: str
) -> None:
    data = tmp_path / "log.csv"
    stick_slip_csv(data, t_scale)
    summary = _import(tmp_path, data, unit)
    (warning,) = summary.warnings
    assert warning.startswith(f"downhole: time column 't' declared in {unit}")
    assert "median step" in warning and "span" in warning
    assert warning.endswith(f"the column looks like {likely}")
    assert f"warning: {warning}" in summary.text()


def test_a_time_column_in_the_right_unit_gives_no_warning(tmp_path: Path) -> None:
    data = tmp_path / "log.csv"
    stick_slip_csv(data, 1000.0)
    assert _import(tmp_path, data, "ms").warnings == ()
