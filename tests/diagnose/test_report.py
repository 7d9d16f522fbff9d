"""The candidate chart of the diagnosis report: one absurd bar does not set its scale."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib.pyplot as plt

from twin.diagnose.report import CHART_LIMIT_PCT, candidate_chart, chart_range


def _candidate(effect: str, pct: float, significant: bool = False) -> SimpleNamespace:
    return SimpleNamespace(effect=effect, total_reduction_pct=pct, significant=significant)


def test_an_absurd_bar_is_cut_at_the_axis_hatched_and_labelled_with_its_value() -> None:
    tried = [
        _candidate("stribeck", 42.0, significant=True),
        _candidate("sensor_delay", 3.0),
        _candidate("topdrive_control", -11_000.0),
    ]
    fig = candidate_chart(tried)
    ax = fig.axes[0]
    lo, hi = ax.get_xlim()
    assert -1.1 * CHART_LIMIT_PCT < lo < -CHART_LIMIT_PCT and 42.0 < hi < 50.0
    bars = ax.patches
    widths = [b.get_width() for b in bars]
    assert widths[:2] == [42.0, 3.0]  # the others at their true length
    assert widths[2] == lo and bars[2].get_hatch() == "//"
    assert [b.get_hatch() for b in bars[:2]] == [None, None]
    assert [t.get_text() for t in ax.texts] == ["\u25c0 -11,000 %"]
    plt.close(fig)


def test_the_range_follows_the_bars_inside_the_limit() -> None:
    lo, hi = chart_range([5.0, 12.0, -3.0])
    assert -4.0 < lo < -3.0 and 12.0 < hi < 13.0
    lo, hi = chart_range([])
    assert lo < 0.0 < hi
