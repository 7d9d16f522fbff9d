"""A diagnosis never simulates through a gap: the longest contiguous part of the log."""

from __future__ import annotations

from dataclasses import replace

import pytest

from twin.data import rig_path
from twin.diagnose.contiguous import gap_bound_of, longest_part
from twin.diagnose.data import Measured, Series, load_measured
from twin.generator import GenerateSettings, generate
from twin.rig import load_rig


@pytest.fixture(scope="module")
def measured(tmp_path_factory: pytest.TempPathFactory) -> Measured:
    out = tmp_path_factory.mktemp("contiguous") / "field.mcap"
    generate(GenerateSettings("field", duration_s=30.0, seed=2, surface_hz=10.0), out)
    return load_measured(out)


def _moved(s: Series, after_s: float, by_s: float) -> Series:
    return Series(s.t_s + by_s * (s.t_s > after_s), s.y)


@pytest.mark.parametrize(("cut_s", "first"), [(25.0, True), (5.0, False)])
def test_the_longest_part_is_diagnosed_and_said(
    measured: Measured, cut_s: float, first: bool, capsys: pytest.CaptureFixture[str]
) -> None:
    bound = gap_bound_of(load_rig(rig_path("field-5200m")))
    assert 10.0 <= bound < 60.0
    assert longest_part(measured, bound) is measured  # no gap, nothing changes
    gapped = replace(
        measured, channels={k: _moved(s, cut_s, 1e4) for k, s in measured.channels.items()}
    )
    part = longest_part(gapped, bound)
    assert part.t_end_s - part.t_start_s < 30.0
    if first:  # the part before the gap: times as they were
        assert part.t_end_s <= cut_s + 0.2 and part.t_start_s == measured.t_start_s
    else:  # the part after the gap, moved to start at 0
        assert part.t_start_s == 0.0 and part.t_end_s == pytest.approx(30.0 - cut_s, abs=0.5)
    assert "longest contiguous part" in part.notes[-1]
    assert "gap: no data" in capsys.readouterr().err
