"""An effect from another distribution joins the registry through the ``twin.effects``
entry point group: the example plug-in is built and installed for real, then used from a
fresh interpreter (the registry reads entry points once per process)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PLUGIN = Path(__file__).resolve().parents[2] / "examples" / "effect_plugin"

CHECK = """
import json, math
from twin.data import rig_path
from twin.physics.base import EFFECTS, BitContext
from twin.physics.model import parse_model
from twin.rig import load_rig
from twin.sim.simulator import Drive, simulate

cls = EFFECTS.get("bit_viscous")
law = "bit_rock: {law: coulomb, params: {mu_static: 0.4, mu_kinetic: 0.4}}\\n"
model = parse_model(law + "effects: [{name: bit_viscous, params: {c_b_nms_rad: 80.0}}]\\n")
effect = model.effect("bit_viscous")
ctx = BitContext(0.0, 5.0, 0.0, 1e5, 0.0, 5200.0, 0.108)
chain = load_rig(rig_path("field-5200m"))
drive = Drive.constant(srpm_rpm=120.0, wob_n=1e5)
tob = []
for m in (model.without_effect("bit_viscous"), model):
    res = simulate(chain, m, drive, duration_s=2.0, start="steady")
    tob.append(float(res.tob_nm[-100:].mean()))
print(json.dumps({
    "module": cls.__module__,
    "names": EFFECTS.names(),
    "params": effect.params(),
    "kinetic": effect.kinetic_torque_nm(ctx, 5.0, 1000.0, ()),
    "yaml": model.yaml_text(),
    "tob_added": tob[1] - tob[0],
    "omega": 120.0 * 2.0 * math.pi / 60.0,
}))
"""


def python(code: str, site: Path | None) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if site is not None:
        env["PYTHONPATH"] = str(site)
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The plug-in built from a copy (the build writes next to its sources) and installed
    into a directory of its own, so the project environment stays as it was."""
    root = tmp_path_factory.mktemp("plugin")
    skip = shutil.ignore_patterns("build", "*.egg-info")
    src = shutil.copytree(PLUGIN, root / "src", ignore=skip)
    target = root / "site"
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
         "--no-index", "--quiet", "--target", str(target), str(src)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    return target


def test_installed_plugin_effect_is_found_and_used(site: Path) -> None:
    out = python(CHECK, site)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got["module"] == "twin_bit_viscous"
    assert "bit_viscous" in got["names"] and "stribeck" in got["names"]
    assert got["params"] == {"c_b_nms_rad": 80.0}
    assert got["kinetic"] == pytest.approx(1000.0 + 80.0 * 5.0)
    assert "name: bit_viscous" in got["yaml"]
    # in a run the plug-in's viscous torque adds c_b * w to the torque on bit
    assert got["tob_added"] == pytest.approx(80.0 * got["omega"], rel=1e-3)


def test_without_the_plugin_the_name_is_unknown() -> None:
    code = (
        "from twin.errors import ConfigError\n"
        "from twin.physics.model import parse_model\n"
        "try:\n"
        "    parse_model('bit_rock: {law: coulomb}\\neffects: [{name: bit_viscous}]\\n')\n"
        "except ConfigError as err:\n"
        "    print(err)\n"
    )
    out = python(code, None)
    assert out.returncode == 0, out.stderr
    assert "unknown effect 'bit_viscous'" in out.stdout
