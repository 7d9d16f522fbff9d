"""``twin calibrate``: a perturbed rig stiffness is recovered with its uncertainty, and a
parameter the data cannot see is refused instead of fitted."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from twin.data import model_path
from twin.physics.model import load_model

TRUE_MU = 0.07  # sliding friction of the SNL truth model (twin/data/models/snl-lab-model.yaml)


def perturbed_model(tmp_path: Path) -> Path:
    d = yaml.safe_load(model_path("snl-lab-model").read_text())
    d["bit_rock"]["params"]["mu_kinetic"] = 1.3 * TRUE_MU
    out = tmp_path / "model.yaml"
    out.write_text(yaml.safe_dump(d))
    return out


def test_calibrate_recovers_a_law_parameter_with_its_uncertainty(generated, twin, tmp_path):
    log = generated("snl-lab", None, {}, 2)
    out = tmp_path / "fitted.yaml"
    proc = twin(
        "calibrate",
        str(log),
        "--model",
        str(perturbed_model(tmp_path)),
        "--fit",
        "law.mu_kinetic",
        "--window",
        "1:15",
        "--out",
        str(out),
    )
    m = re.search(r"law.mu_kinetic = ([\d.e+-]+) \+- ([\d.e+-]+)", proc.stdout)
    assert m, proc.stdout
    mu, sd = float(m.group(1)), float(m.group(2))
    assert mu == pytest.approx(TRUE_MU, rel=0.05)
    assert 0 < sd < 0.5 * mu
    assert "validation window 15..30" in proc.stdout
    assert load_model(out).law.params()["mu_kinetic"] == pytest.approx(mu, rel=1e-3)
    assert not out.with_suffix(".rig.yaml").exists()  # no rig parameter was fitted
    line = next(x for x in proc.stdout.splitlines() if x.strip().startswith("tob_nm"))
    before, after = (
        float(v) for v in re.findall(r"validation ([\d.e+-]+) -> ([\d.e+-]+)", line)[0]
    )
    assert after < 0.5 * before


def test_a_parameter_the_data_cannot_see_is_refused(generated, twin_any, tmp_path) -> None:
    # the top of the Aberdeen rig follows its set point exactly: its inertia changes nothing
    log = generated("aberdeen-lab", None, {}, 2)
    out = tmp_path / "fitted.yaml"
    proc = twin_any(
        "calibrate",
        str(log),
        "--model",
        str(model_path("aberdeen-lab-model")),
        "--fit",
        "rig.inertias.0",
        "--window",
        "2:20",
        "--out",
        str(out),
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "not identifiable" in proc.stderr and "rig.inertias.0" in proc.stderr
    assert not out.exists()
