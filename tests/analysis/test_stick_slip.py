"""The stick-slip index (seed 000 Eq. 6) against the set point and against the mean speed."""

from __future__ import annotations

import numpy as np
import pytest

from twin.analysis.stick_slip import stick_slip_index_pct
from twin.errors import TwinError


def test_stick_slip_index_against_set_point_and_mean() -> None:
    rpm = np.array([0.0, 120.0, 300.0, 120.0])
    assert stick_slip_index_pct(rpm, 120.0) == pytest.approx(300.0 / 240.0 * 100)
    assert stick_slip_index_pct(rpm, float(np.mean(rpm))) == pytest.approx(300.0 / 270.0 * 100)
    assert stick_slip_index_pct([2.0] * 5, 19.1) == 0.0


@pytest.mark.parametrize(("speed", "reference"), [([], 120.0), ([1.0, 2.0], 0.0)])
def test_stick_slip_index_refuses_an_empty_window_and_no_reference(
    speed: list[float], reference: float
) -> None:
    with pytest.raises(TwinError, match="stick-slip index"):
        stick_slip_index_pct(speed, reference)
