"""An effect installed as a plug-in (examples/effect_plugin, entry point ``twin.effects``) is
a candidate like the built-in ones: hidden in a generated log, the diagnosis finds it."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from twin.data import model_path

PLUGIN = Path(__file__).resolve().parents[2] / "examples" / "effect_plugin"
C_B = 30.0  # N·m·s/rad


@pytest.fixture(scope="module")
def env(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("plugin")
    src = shutil.copytree(
        PLUGIN, root / "src", ignore=shutil.ignore_patterns("build", "*.egg-info")
    )
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
         "--no-index", "--quiet", "--target", str(root / "site"), str(src)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    return {**os.environ, "PYTHONPATH": str(root / "site")}


def test_plugin_effect_is_a_candidate_and_is_found(env, tmp_path, twin) -> None:
    code = (
        "import json\nfrom twin.data import model_path\nfrom twin.physics.model import "
        "load_model\nfrom twin.diagnose.suggest import candidates\n"
        "print(json.dumps(candidates(load_model(model_path('field-model1')))))"
    )
    names = json.loads(
        subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
            check=True,
        ).stdout
    )
    assert "bit_viscous" in names and "stribeck" in names
    log = tmp_path / "log.mcap"
    twin(
        "generate",
        "field",
        "--duration",
        "30",
        "--seed",
        "5",
        "--effect",
        f"bit_viscous:c_b_nms_rad={C_B}",
        "--out",
        str(log),
        env=env,
        timeout_s=900,
    )
    out = tmp_path / "diag"
    twin(
        "diagnose",
        str(log),
        "--model",
        str(model_path("field-model1")),
        "--out",
        str(out),
        "--effects",
        "bit_viscous,stribeck,mud_damping",
        env=env,
        timeout_s=900,
    )
    d = json.loads((out / "diagnosis.json").read_text())
    best = d["suggestions"][0]
    assert best["effect"] == "bit_viscous"
    assert best["params"]["c_b_nms_rad"] == pytest.approx(C_B, rel=0.25)
    assert best["reduction_pct"] >= 50.0
