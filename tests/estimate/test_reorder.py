"""The reorder window: samples leave in time order, once every live stream has reached
them, once they are older than the window, or at the end."""

from __future__ import annotations

from twin.estimate.intake import Sample
from twin.estimate.reorder import ReorderWindow

WINDOW_S = 0.5


def _s(stream: str, t_s: float) -> Sample:
    return Sample(stream, t_s, int(t_s * 1e9), {}, None, None)


def _arrive(w: ReorderWindow, *samples: Sample) -> ReorderWindow:
    for s in samples:
        w = w.seen(s).hold(s)
    return w


def _drain(w: ReorderWindow, flush: bool = False) -> tuple[ReorderWindow, list[Sample]]:
    out = []
    while (released := w.release(WINDOW_S, flush)) is not None:
        w, s = released
        out.append(s)
    return w, out


def test_a_sample_waits_for_the_other_live_stream() -> None:
    w = _arrive(ReorderWindow(), _s("downhole", 0.0), _s("surface", 0.2), _s("surface", 0.1))
    w, out = _drain(w)
    assert [(s.stream, s.t_s) for s in out] == [("downhole", 0.0)]
    w, out = _drain(_arrive(w, _s("downhole", 0.15)))
    assert [(s.stream, s.t_s) for s in out] == [("surface", 0.1), ("downhole", 0.15)]
    assert [s.t_s for s in w.pending] == [0.2]


def test_older_than_the_window_or_silent_streams_hold_nothing_up() -> None:
    w = _arrive(ReorderWindow(), _s("downhole", 0.0), _s("surface", 0.1))
    w, out = _drain(_arrive(w, _s("surface", 0.7)))
    # 0.1 is 0.6 s older than the newest: let go; the downhole stream is not live any more
    assert [s.t_s for s in out] == [0.0, 0.1, 0.7]
    assert w.pending == ()


def test_equal_times_leave_in_stream_order_and_flush_empties() -> None:
    w = _arrive(ReorderWindow(), _s("surface", 0.3), _s("downhole", 0.3), _s("surface", 0.1))
    assert [(s.stream, s.t_s) for s in w.pending] == [
        ("surface", 0.1),
        ("downhole", 0.3),
        ("surface", 0.3),
    ]
    w, out = _drain(w, flush=True)
    assert len(out) == 3 and w.pending == ()
    assert w.release(WINDOW_S, flush=True) is None
