"""Stability maps, locally and on Dask."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from twin.analysis.stability import parse_range, run_dask, run_local, stability_map
from twin.data import model_path, rig_path
from twin.errors import TwinError
from twin.physics.model import load_model
from twin.rig import load_rig

FIELD = load_rig(rig_path("field-5200m"))
MODEL1 = load_model(model_path("field-model1"))
MODEL2 = load_model(model_path("field-model2"))


def test_parse_range() -> None:
    assert parse_range("60:180:13", "srpm")[:2] == [60.0, 70.0]
    assert parse_range("245e3", "wob") == [245e3]
    with pytest.raises(TwinError, match="--wob"):
        parse_range("1:2", "wob")


@pytest.fixture(scope="module")
def maps():
    """Both seed laws on the default grid of ``twin map`` (60:180:13 rpm x 50:300:11 kN)."""
    srpm = parse_range("60:180:13", "srpm")
    wob = parse_range("50e3:300e3:11", "wob")
    return tuple(
        stability_map(FIELD, m, srpm, wob, duration_s=60.0, start="rest") for m in (MODEL1, MODEL2)
    )


def test_model1_is_in_full_stick_slip_at_the_field_sample() -> None:
    one = stability_map(
        FIELD,
        MODEL1,
        [120.0],
        [244.2e3],
        duration_s=60.0,
        start="rest",
        runner=lambda spec, pts: run_local(spec, pts, workers=1),
    )
    assert one.ss_pct[0][0] > 100.0  # seed 000 field sample 2


def test_model2_region_without_full_stick_slip_is_larger(maps) -> None:
    m1, m2 = maps
    ss1, ss2 = np.asarray(m1.ss_pct), np.asarray(m2.ss_pct)
    assert ss1.shape == (11, 13)
    # stable in the seed's sense: the bit never stops (SS < 100 %)
    assert np.count_nonzero(ss2 < 100) >= 1.2 * np.count_nonzero(ss1 < 100)


def test_both_maps_jump_between_low_ss_and_full_stick_slip(maps) -> None:
    for smap in maps:
        ss = np.asarray(smap.ss_pct)
        assert ss.min() < 30 and ss.max() > 100
        assert np.mean((ss > 50) & (ss < 90)) < 0.1  # few points in between: a jump


def test_map_on_a_dask_cluster_equals_the_local_map() -> None:
    distributed = pytest.importorskip("distributed")
    points = [(120.0, 244.2e3), (180.0, 50e3)]
    spec_map = dict(duration_s=30.0, window_s=10.0, start="rest")
    local = stability_map(FIELD, MODEL1, [120.0, 180.0], [50e3], runner=run_local, **spec_map)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        remote = stability_map(
            FIELD,
            MODEL1,
            [120.0, 180.0],
            [50e3],
            runner=lambda spec, pts: run_dask(spec, pts, cluster.scheduler_address),
            **spec_map,
        )
    # same code and inputs; only BLAS summation order may differ between processes
    np.testing.assert_allclose(remote.ss_pct, local.ss_pct, rtol=1e-9)
    assert len(points) == len(local.ss_pct[0])


def test_unreachable_scheduler_is_a_clear_error() -> None:
    with pytest.raises(TwinError, match="Dask scheduler"):
        list(run_dask(None, [(1.0, 1.0)], "tcp://127.0.0.1:9"))  # type: ignore[arg-type]


def test_map_command_writes_json_and_png(tmp_path) -> None:
    out = tmp_path / "map.json"
    png = tmp_path / "map.png"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "twin",
            "map",
            str(rig_path("field-5200m")),
            "--model",
            str(model_path("field-model1")),
            "--srpm",
            "100:140:2",
            "--wob",
            "244.2e3",
            "--duration",
            "30",
            "--start",
            "rest",
            "--out",
            str(out),
            "--png",
            str(png),
        ],
        check=True,
        timeout=120,
        capture_output=True,
    )
    data = json.loads(out.read_text())
    assert data["srpm_rpm"] == [100.0, 140.0]
    assert data["wob_n"] == [244.2e3]
    assert len(data["ss_pct"]) == 1 and len(data["ss_pct"][0]) == 2
    assert data["start"] == "rest"
    assert data["rig"]["name"] == "field-5200m"
    assert data["model"]["bit_rock"]["law"] == "field_piecewise"
    assert png.stat().st_size > 10_000
