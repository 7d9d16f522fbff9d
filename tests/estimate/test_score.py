"""``twin estimate --score`` on a log without a truth topic, as a measured log is: the
withheld downhole stream is the reference of a surface-only run, the naive baselines come
on the same samples, and a run that cannot score or estimate fails with its reason."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from replay.mcaplog import read_log
from twin.data import model_path
from twin.generator import GenerateSettings, generate

MODEL = str(model_path("field-model1"))
UFRJ_DOCS = Path(__file__).resolve().parents[2] / "docs" / "diagnosis"


@pytest.fixture(scope="module")
def logs(
    tmp_path_factory: pytest.TempPathFactory, rewrite_log: Callable[..., Path]
) -> dict[str, Path]:
    """A generated 40 s field log in stick-slip (``truth``), the same as measured (no truth
    topic), and measured with the weight on bit only downhole."""
    root = tmp_path_factory.mktemp("score")
    truth = root / "truth.mcap"
    generate(GenerateSettings("field", duration_s=40.0, seed=2, surface_hz=50.0), truth)

    def measured(topic: str, log_ns: int, fields: dict) -> tuple[int, dict] | None:
        return None if topic == "truth" else (log_ns, fields)

    def no_surface_wob(topic: str, log_ns: int, fields: dict) -> tuple[int, dict] | None:
        if topic == "surface":
            fields["wob_n"] = None  # not measured at surface
        return measured(topic, log_ns, fields)

    return {
        "truth": truth,
        "measured": rewrite_log(truth, root / "measured.mcap", measured),
        "downhole_wob": rewrite_log(truth, root / "downhole-wob.mcap", no_surface_wob),
    }


def _rmse(block: dict[str, Any]) -> float:
    return float(block["bit_rpm_rmse"])


def _scores(twin: Callable[..., Any], log: Path, *extra: str) -> dict[str, Any]:
    return json.loads(twin("estimate", str(log), "--model", MODEL, "--score", *extra).stdout)


def test_surface_only_is_scored_against_the_withheld_downhole_stream(
    logs: dict[str, Path], twin: Callable[..., Any]
) -> None:
    by_truth = _scores(twin, logs["truth"], "--no-downhole")
    by_downhole = _scores(twin, logs["measured"], "--no-downhole")
    assert by_truth["reference"] == "truth"
    assert by_downhole["reference"] == "downhole (withheld)"
    # the same estimates through two references: the downhole sensor is the truth plus its
    # noise (1 rpm here) on its own clock, mapped back by the log's scenario record; its
    # telemetry outages are left out, not interpolated, and counted
    n_truth, n_down = by_truth["realtime"]["all"]["n"], by_downhole["realtime"]["all"]["n"]
    assert by_truth["realtime_without_reference"] == 0
    assert 0 < by_downhole["realtime_without_reference"] == n_truth - n_down
    a, b = _rmse(by_truth["realtime"]["all"]), _rmse(by_downhole["realtime"]["all"])
    assert abs(a - b) < 0.25 * a + 1.0, (a, b)


def test_every_score_comes_with_the_naive_baselines_on_the_same_samples(
    logs: dict[str, Path], twin: Callable[..., Any]
) -> None:
    scores = _scores(twin, logs["measured"], "--no-downhole")
    n = scores["realtime"]["all"]["n"]
    base = scores["baselines"]
    assert set(base) == {"top_speed", "mean_top_speed"}
    assert all(b["n"] == n for b in base.values())
    # in stick-slip the top speed is a poor bit speed, and a constant is worse still; the
    # twin beats both
    filt = _rmse(scores["realtime"]["all"])
    assert filt < _rmse(base["top_speed"]) < _rmse(base["mean_top_speed"]) * 1.5
    assert base["mean_top_speed"]["bit_rpm_rmse_pct_of_srpm"] > 30.0


def _failed(done: Any) -> list[str]:
    assert done.returncode == 2, done.stdout + done.stderr
    return [ln for ln in done.stderr.splitlines() if ln.startswith("twin estimate: error")]


def test_a_score_that_cannot_be_made_fails_before_the_filter_runs(
    logs: dict[str, Path], twin_any: Callable[..., Any], tmp_path: Path
) -> None:
    out = tmp_path / "est.mcap"
    done = twin_any(
        "estimate", str(logs["measured"]), "--model", MODEL, "--score", "--out", str(out)
    )
    (line,) = _failed(done)
    assert "no truth topic to score against" in line and "--no-downhole" in line, line
    assert not out.exists()  # the filter did not run


def test_a_log_within_the_left_out_start_up_is_not_scored_on_nothing(
    twin_any: Callable[..., Any], twin: Callable[..., Any], tmp_path: Path
) -> None:
    short = tmp_path / "short.mcap"
    generate(GenerateSettings("field", duration_s=8.0, seed=2, surface_hz=50.0), short)
    out = tmp_path / "est.mcap"
    done = twin_any("estimate", str(short), "--model", MODEL, "--score", "--out", str(out))
    (line,) = _failed(done)
    assert "nothing to score" in line and "first 10 s" in line and str(short) in line, line
    assert "--score-skip" in line, line
    assert not out.exists()  # refused before the filter ran
    scores = _scores(twin, short, "--score-skip", "2")
    assert scores["skip_s"] == 2.0 and scores["realtime"]["all"]["n"] > 0


def test_a_run_without_weight_on_bit_is_an_error_that_says_how_to_give_it(
    logs: dict[str, Path], twin_any: Callable[..., Any], twin: Callable[..., Any], tmp_path: Path
) -> None:
    out = tmp_path / "est.mcap"
    log = str(logs["downhole_wob"])
    done = twin_any("estimate", log, "--model", MODEL, "--no-downhole", "--out", str(out))
    (line,) = _failed(done)
    assert "no estimate: no weight on bit in the surface stream" in line and "--wob" in line
    # fused, the downhole stream gives it; surface-only, --wob does
    assert "bit_state" in twin("estimate", log, "--model", MODEL).stdout
    given = twin(
        "estimate", log, "--model", MODEL, "--no-downhole", "--wob", "190e3", "--out", str(out)
    )
    n_surface = read_log(logs["downhole_wob"]).counts()["surface"]
    assert read_log(out).counts()["bit_state"] == n_surface, given.stdout


def test_the_ufrj_import_is_scored_surface_only_against_its_downhole_stream(
    twin: Callable[..., Any], ufrj_log: Path, record_result: Callable[..., None]
) -> None:
    """The one real log: one acquisition (the import says so), the weight on bit only
    downhole, so a surface-only run is given it; scored against the withheld stream with
    the baselines beside."""
    log = ufrj_log
    rig, model = UFRJ_DOCS / "ufrj-rig.yaml", UFRJ_DOCS / "ufrj-tanh.yaml"
    args = ("estimate", str(log), "--rig", str(rig), "--model", str(model), "--no-downhole")
    scores = json.loads(twin(*args, "--wob", "550", "--score").stdout)
    assert scores["reference"] == "downhole (withheld)"
    assert scores["downhole_clock"]["source"].startswith("import record")
    assert scores["downhole_clock"]["offset_s"] == 0.0
    n = scores["realtime"]["surface-only"]["n"]
    assert n > 0 and {b["n"] for b in scores["baselines"].values()} == {n}
    record_result(
        "ufrj_estimate",
        **{
            f: {
                k: scores[f]["surface-only"][k]
                for k in ("bit_rpm_rmse_pct_of_srpm", "coverage_2sigma")
            }
            for f in ("realtime", "smoothed")
        },
        baselines={k: v["bit_rpm_rmse_pct_of_srpm"] for k, v in scores["baselines"].items()},
        stick_slip_resolved=scores["stick_slip_resolved"],
    )
