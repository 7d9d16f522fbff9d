"""Natural frequencies of the seed 000 string."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from twin.analysis.modes import natural_frequencies
from twin.data import rig_path
from twin.rig import load_rig, parse_rig

FIELD = yaml.safe_load(rig_path("field-5200m").read_text())


def chain_at(element_length: float):
    return parse_rig(yaml.safe_dump(dict(FIELD, discretization={"element_length": element_length})))


def test_seed_string_first_flexible_modes() -> None:
    chain = load_rig(rig_path("field-5200m"))
    free = natural_frequencies(chain, "free", 3).frequencies_hz
    fixed = natural_frequencies(chain, "top_fixed", 3).frequencies_hz
    assert free[0] == 0.0  # rigid-body mode
    assert free[1] == pytest.approx(0.167, abs=0.001)  # seed 000: 0.17 Hz
    assert fixed[0] == pytest.approx(0.131, abs=0.001)  # seed 000: stick-slip about 0.13 Hz


def test_frequencies_converge_as_elements_shrink() -> None:
    lengths = [800.0, 400.0, 200.0, 100.0, 50.0, 25.0]
    f = np.array([natural_frequencies(chain_at(h), "free", 4).frequencies_hz[1:] for h in lengths])
    steps = np.abs(np.diff(f, axis=0)).max(axis=1)
    assert np.all(np.diff(steps) < 0), steps  # every halving changes less than the previous
    assert steps[-1] / f[-1].max() < 1e-3


def test_modes_command_prints_json() -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "twin",
            "modes",
            str(rig_path("field-5200m")),
            "--boundary",
            "top_fixed",
            "--count",
            "3",
            "--json",
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    data = json.loads(out.stdout)
    assert data["boundary"] == "top_fixed"
    assert data["elements"] == 52
    assert len(data["frequencies_hz"]) == 3
    assert data["frequencies_hz"][0] == pytest.approx(0.131, abs=0.001)
