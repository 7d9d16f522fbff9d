"""The demo log of ``twin up``: generated once per settings, then reused."""

from __future__ import annotations

from pathlib import Path

from replay.mcaplog import read_log
from twin.up import demo_log


def test_the_generated_log_is_made_once_and_reused(tmp_path: Path) -> None:
    said: list[str] = []
    first = demo_log(tmp_path, 5.0, 3, said.append)
    stamp = first.stat().st_mtime_ns
    again = demo_log(tmp_path, 5.0, 3, said.append)
    assert again == first and again.stat().st_mtime_ns == stamp
    assert "(generated" in said[0] and said[1] == f"log: {first} (cached)"
    log = read_log(first)
    assert log.metadata["scenario"]["name"] == "field"
    assert "formation_change" in log.metadata["scenario"]["truth_model"]
    assert demo_log(tmp_path, 5.0, 4, said.append) != first  # other settings, other log
