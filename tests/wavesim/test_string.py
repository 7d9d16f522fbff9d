"""The wave-equation string: its grid and its natural frequencies, against the lumped chain."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import yaml

from twin.analysis.modes import natural_frequencies
from twin.data import rig_path
from twin.errors import WaveSimError
from twin.rig import load_rig
from twin.wavesim.string import load_wave_string, wave_string_from_dict

FIELD = rig_path("field-5200m")


@pytest.mark.parametrize(("top", "boundary"), [("free", "free"), ("fixed", "top_fixed")])
def test_frequencies_agree_with_the_lumped_chain(
    top: str, boundary: str, record_result: Callable[..., None]
) -> None:
    # Two routes: transfer matrices of the exact wave equation, and the eigenvalues of the
    # 100 m lumped chain. Four modes lie far below the chain's element frequency, so they
    # agree to discretization error.
    exact = load_wave_string(FIELD).frequencies_hz(4, top=top)
    lumped = natural_frequencies(load_rig(FIELD), boundary, 5).frequencies_hz
    lumped = np.array(lumped[1:] if boundary == "free" else lumped[:4])
    assert exact == pytest.approx(lumped, rel=2e-3)
    assert exact[0] == pytest.approx(0.1666 if top == "free" else 0.1307, abs=5e-4)
    for i, (a, b) in enumerate(zip(exact, lumped, strict=True)):
        record_result(
            "wavesim_crosscheck",
            quantity=f"flexible mode {i + 1}, top {top} (Hz)",
            wave=a,
            lumped=b,
            lumped_setup="100 m elements",
        )


def test_a_uniform_bar_between_free_ends_has_its_textbook_modes() -> None:
    # f_n = n c / (2 L) for a free-free bar without end inertias (the top drive made tiny).
    d = yaml.safe_load(FIELD.read_text())
    d["string"] = [{"name": "pipe", "od": 0.14, "id": 0.119, "length": 1000.0}]
    d["top_drive"]["inertia"] = 1e-9
    s = wave_string_from_dict(d, "bar")
    c = s.wave_speed_m_s
    assert s.frequencies_hz(3) == pytest.approx([n * c / 2000.0 for n in (1, 2, 3)], rel=1e-6)


def test_the_grid_keeps_the_length_and_lumps_the_short_sections() -> None:
    s = load_wave_string(FIELD)
    grid = s.grid(1e-3)
    assert abs(grid.node_depth_m[-1] - s.length_m) <= grid.cell_m / 2
    assert grid.cell_m == pytest.approx(s.wave_speed_m_s * 1e-3)
    bit = s.sections[-1]  # 0.25 m, far below a 3.3 m cell
    assert grid.inertia_kg_m2[-1] == pytest.approx(s.inertia_per_m(bit) * bit.length_m)
    assert grid.inertia_kg_m2[0] == 1000.0
    # the total inertia is kept within a cell's worth of the heaviest section
    total = sum(s.inertia_per_m(x) * x.length_m for x in s.sections) + 1000.0
    cells = np.sum(grid.impedance_nms / s.wave_speed_m_s * grid.cell_m)
    heaviest = max(s.inertia_per_m(x) for x in s.sections) * grid.cell_m
    assert abs(cells + grid.inertia_kg_m2.sum() - total) <= 3 * heaviest
    assert grid.node_lengths_m(0.0, 1e5).sum() == pytest.approx(grid.node_depth_m[-1])


def test_rigs_without_geometry_and_bad_numbers_are_refused() -> None:
    with pytest.raises(WaveSimError, match="needs a rig with geometry"):
        load_wave_string(rig_path("puc-lab"))
    d = yaml.safe_load(FIELD.read_text())
    d["string"][0]["od"] = math.inf
    with pytest.raises(WaveSimError, match=r"string\[0\]\.od must be a finite number"):
        wave_string_from_dict(d, "rig.yaml")
    d = yaml.safe_load(FIELD.read_text())
    d["string"][1]["id"] = 0.2
    with pytest.raises(WaveSimError, match=r"string\[1\]: id 0.2 m must be below od"):
        wave_string_from_dict(d, "rig.yaml")
    with pytest.raises(WaveSimError, match="fewer than two"):
        load_wave_string(FIELD).grid(2.0)
