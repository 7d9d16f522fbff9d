"""The walk-through on a generated log with the real commands: ``twin diagnose`` (compare,
where it fails, suggestions, ladder, ARX residual), the report in headless Chromium,
``twin model add --from`` and the diagnosis of the extended model: the error falls."""

from __future__ import annotations

import base64
import io
import itertools
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import yaml

from twin.data import model_path
from twin.diagnose.setup import load_case
from twin.diagnose.suggest import chance_costs

STRIBECK = {"delta_mu": 0.2, "omega_s": 1.0}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def chromium_dom(html: Path) -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("chromium is not installed (CI installs the Debian package)")
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [
                exe,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile}",
                "--dump-dom",
                html.resolve().as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


@pytest.fixture(scope="module")
def diagnosed(generated, twin, tmp_path_factory) -> dict:
    log = generated("field", "stribeck", STRIBECK, 1)
    out = tmp_path_factory.mktemp("diag")
    proc = twin(
        "diagnose",
        str(log),
        "--model",
        str(model_path("field-model1")),
        "--out",
        str(out),
        "--effects",
        "stribeck,hysteresis,bit_lobes",
        "--ladder",
        "--residual",
        "arx",
    )
    return {
        "log": log,
        "out": out,
        "stdout": proc.stdout,
        "data": json.loads((out / "diagnosis.json").read_text()),
    }


def test_diagnosis_json_holds_metrics_failures_suggestions_ladder(diagnosed) -> None:
    d = diagnosed["data"]
    assert {"omega_bit_rad_s", "downhole_torque_nm", "surface_torque_nm"} <= set(
        d["metrics"]["channels"]
    )
    assert d["failures"] and {"t_start", "t_end", "regime", "share_of_error"} <= set(
        d["failures"][0]
    )
    best = d["suggestions"][0]
    assert best["effect"] == "stribeck"
    assert {"effect", "params", "rmse_before", "rmse_after", "reduction_pct", "evidence"} <= set(
        best
    )
    assert best["rmse_after"] < best["rmse_before"] and best["evidence"]["text"]
    ladder = d["ladder"]
    assert ladder[0]["model"] == "base" and ladder[1]["added"] == "stribeck"
    costs = [r["validation_cost"] for r in ladder]
    assert all(b < a for a, b in itertools.pairwise(costs))
    assert d["residual_model"]["label"].startswith("non-physical")
    assert "stribeck" in d["verdict"] and "stribeck" in diagnosed["stdout"]


def test_report_renders_in_headless_chromium_with_its_plots(diagnosed) -> None:
    report = diagnosed["out"] / "report.html"
    text = report.read_text()
    assert "<script" not in text and 'src="http' not in text  # self-contained
    dom = chromium_dom(report)
    uris = re.findall(r'<img[^>]+src="data:image/png;base64,([^"]+)"', dom)
    assert len(uris) >= 5, f"{len(uris)} plots in the rendered page"
    for uri in uris:
        png = base64.b64decode(uri)
        assert png.startswith(PNG_MAGIC) and len(png) > 5000
    assert "Which effect is missing" in dom and "stribeck" in dom


def test_model_add_from_the_diagnosis_and_the_error_falls(diagnosed, twin, tmp_path) -> None:
    new = tmp_path / "field-plus.yaml"
    twin(
        "model",
        "add",
        str(model_path("field-model1")),
        "stribeck",
        "--from",
        str(diagnosed["out"] / "diagnosis.json"),
        "--out",
        str(new),
    )
    d = yaml.safe_load(new.read_text())
    added = next(e for e in d["effects"] if e["name"] == "stribeck")
    assert added["params"] == diagnosed["data"]["suggestions"][0]["params"]
    out = tmp_path / "again"
    twin(
        "diagnose",
        str(diagnosed["log"]),
        "--model",
        str(new),
        "--out",
        str(out),
        "--effects",
        "hysteresis",
    )
    again = json.loads((out / "diagnosis.json").read_text())
    ch = "omega_bit_rad_s"
    before = diagnosed["data"]["metrics"]["channels"][ch]["rmse"]
    assert again["metrics"]["channels"][ch]["rmse"] < 0.5 * before


def test_model_add_with_params_and_bad_requests(twin, twin_any, tmp_path) -> None:
    new = tmp_path / "m.yaml"
    twin(
        "model",
        "add",
        str(model_path("field-model1")),
        "bit_lobes",
        "--params",
        "n=3,a=0.15",
        "--out",
        str(new),
    )
    eff = yaml.safe_load(new.read_text())["effects"][0]
    assert eff == {"name": "bit_lobes", "params": {"n": 3, "a": 0.15, "phase_rad": 0.0}}
    bad = twin_any(
        "model",
        "add",
        str(model_path("field-model1")),
        "stribek",
        "--out",
        str(tmp_path / "x.yaml"),
    )
    assert bad.returncode == 2 and "did you mean stribeck" in bad.stderr
    bad = twin_any(
        "model",
        "add",
        str(model_path("field-model1")),
        "stribeck",
        "--params",
        "delta_mu=2",
        "--out",
        str(tmp_path / "x.yaml"),
    )
    assert bad.returncode == 2 and "delta_mu" in bad.stderr


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_shows_on_a_terminal_and_not_in_a_pipe(generated, monkeypatch) -> None:
    case = load_case(
        str(generated("field", None, {}, 1)), str(model_path("field-model1")), None, None, None
    )
    for stream, shown in ((_Terminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        costs = chance_costs(
            case.meas, case.chain, case.model, case.windows, case.dt_s, n=2, progress=True
        )
        assert costs.shape == (2,)
        assert ("input noise" in stream.getvalue() and "2/2" in stream.getvalue()) == shown
