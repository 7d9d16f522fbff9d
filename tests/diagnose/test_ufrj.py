"""Real data: the UFRJ lab log imported with ``twin import ufrj``, a lumped rig and the
reversible tanh law calibrated on one window, the diagnosis on another window: it names
the missing effect or says what the residual is, with the error before and after."""

from __future__ import annotations

import json
import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[2] / "docs" / "diagnosis"


def test_calibrate_on_one_window_diagnose_on_another(ufrj_log, twin, tmp_path) -> None:
    fitted = tmp_path / "fitted.yaml"
    proc = twin(
        "calibrate",
        str(ufrj_log),
        "--rig",
        str(DOCS / "ufrj-rig.yaml"),
        "--model",
        str(DOCS / "ufrj-tanh.yaml"),
        "--fit",
        "rig.stiffness.0,law.b0",
        "--window",
        "5:15",
        "--validation",
        "15:25",
        "--iterations",
        "4",
        "--dt",
        "0.002",
        "--out",
        str(fitted),
    )
    tob = next(x for x in proc.stdout.splitlines() if x.strip().startswith("tob_nm"))
    fit_before, fit_after = (
        float(v) for v in re.findall(r"fit ([\d.e+-]+) -> ([\d.e+-]+)", tob)[0]
    )
    assert fit_after <= fit_before
    assert re.search(r"rig.stiffness.0 = [\d.e+-]+ \+- [\d.e+-]+", proc.stdout)
    out = tmp_path / "diag"
    twin(
        "diagnose",
        str(ufrj_log),
        "--rig",
        str(fitted.with_suffix(".rig.yaml")),
        "--model",
        str(fitted),
        "--window",
        "15:25",
        "--dt",
        "0.002",
        "--effects",
        "hysteresis,stribeck",
        "--out",
        str(out),
    )
    d = json.loads((out / "diagnosis.json").read_text())
    assert set(d["metrics"]["channels"]) >= {"omega_bit_rad_s", "tob_nm"}
    assert d["windows"]["analysis"] == [15.0, 25.0]
    tried = d["suggestions"] + d["not_above_noise"]
    assert {s["effect"] for s in tried} == {"hysteresis", "stribeck"}
    for s in tried:
        assert s["rmse_before"] > 0 and s["rmse_after"] > 0 and s["evidence"]["text"]
    if d["suggestions"]:
        assert d["verdict"].startswith(f"missing effect: {d['suggestions'][0]['effect']}")
    else:  # honest: what the residual is, instead of a forced suggestion
        assert d["verdict"].startswith("no effect in the library") and "Hz" in d["verdict"]
    assert (out / "report.html").stat().st_size > 20_000
