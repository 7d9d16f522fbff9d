"""Bad input to the data-plane commands ends in one clear error line and exit code 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from twin.cli import main
from twin.generator import GenerateSettings, generate


@pytest.fixture(scope="module")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "small.mcap"
    generate(GenerateSettings("puc-lab", duration_s=2.0), path)
    return path


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["replay", "{missing}", "--rig-id", "R", "--connect", "{closed}"], "cannot read"),
        (["replay", "{log}", "--rig-id", "a/b", "--connect", "{closed}"], "one key chunk"),
        (
            ["replay", "{log}", "--rig-id", "R", "--connect", "{closed}"],
            "cannot open a zenoh session",
        ),
        (
            ["record", "--rig-id", "R", "--out", "{tmp}", "--connect", "{closed}"],
            "cannot open a zenoh",
        ),
        (
            ["record", "--rig-id", "R", "--out", "{tmp}", "--rotate-s", "0"],
            "--rotate-s must be > 0",
        ),
        (["import", "ufrj", "{missing}", "--out", "{tmp}/x.mcap"], "cannot read as a MATLAB file"),
    ],
)
def test_errors_are_one_clear_line(
    args: list[str],
    message: str,
    small_log: Path,
    closed_endpoint: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    values = {
        "log": small_log,
        "missing": tmp_path / "missing.mcap",
        "closed": closed_endpoint,
        "tmp": tmp_path,
    }
    assert main([a.format(**values) for a in args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith(f"twin {args[0]}: error:"), err
    assert err.count("\n") == 1
