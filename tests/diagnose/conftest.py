"""Logs for the diagnosis tests, generated once per session with the real ``twin generate``
(hidden effects in the truth model), and the ``twin`` command as a subprocess."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pytest

DURATION_S = 30.0


def run_twin(*args: str, timeout_s: float = 600.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "twin", *args], capture_output=True, text=True, timeout=timeout_s
    )


@pytest.fixture(scope="session")
def twin_any() -> Callable[..., subprocess.CompletedProcess[str]]:
    """``twin_any(*args)``: run the command, whatever its exit code."""
    return run_twin


@pytest.fixture(scope="session")
def twin() -> Callable[..., subprocess.CompletedProcess[str]]:
    """``twin(*args)``: run the command, assert it succeeded, return the process."""

    def call(*args: str, timeout_s: float = 600.0) -> subprocess.CompletedProcess[str]:
        proc = run_twin(*args, timeout_s=timeout_s)
        assert proc.returncode == 0, f"twin {' '.join(args)}:\n{proc.stdout}\n{proc.stderr}"
        return proc

    return call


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
