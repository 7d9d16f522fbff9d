"""Rig and model descriptions shipped with the package (seed cases)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def rig_path(name: str) -> Path:
    return Path(str(resources.files(__name__).joinpath("rigs", f"{name}.yaml")))


def model_path(name: str) -> Path:
    return Path(str(resources.files(__name__).joinpath("models", f"{name}.yaml")))
