"""Logs for the diagnosis tests, generated once per session with the real ``twin generate``
(hidden effects in the truth model)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pytest

DURATION_S = 30.0


@pytest.fixture(scope="session")
def generated(
    tmp_path_factory: pytest.TempPathFactory, twin: Callable[..., Any]
) -> Callable[..., Path]:
    """``generated(scenario, effect, params, seed[, duration_s])``: a log with that hidden
    effect (effect None: none; default duration ``DURATION_S``), made on first use."""
    root = tmp_path_factory.mktemp("logs")
    made: dict[str, Path] = {}

    def make(
        scenario: str,
        effect: str | None,
        params: Mapping[str, Any],
        seed: int,
        duration_s: float | None = None,
    ) -> Path:
        duration_s = duration_s or DURATION_S
        spec = effect and f"{effect}:" + ",".join(f"{k}={v}" for k, v in params.items())
        key = f"{scenario}-{spec or 'none'}-{seed}-{duration_s}"
        if key not in made:
            out = root / f"{len(made)}.mcap"
            args = ["generate", scenario, "--duration", str(duration_s), "--seed", str(seed)]
            twin(*args, *(["--effect", spec] if spec else []), "--out", str(out))
            made[key] = out
        return made[key]

    return make
