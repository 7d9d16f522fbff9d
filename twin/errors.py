"""Exception hierarchy of the ``twin`` package: every error raised on purpose is a TwinError."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from replay import ReplayError


class TwinError(Exception):
    """Root of every error the twin raises on purpose."""


class ConfigError(TwinError):
    """A rig, model or scenario description is invalid; names the file, the key and the value."""

    def __init__(self, source: str, key: str, value: object, problem: str) -> None:
        self.source = source
        self.key = key
        self.value = value
        self.problem = problem
        super().__init__(f"{source}: {key} = {value!r}: {problem}")


class UnknownNameError(TwinError, KeyError):
    """A law, effect or scenario name is not registered; lists the closest registered names."""

    def __init__(self, kind: str, name: str, known: Iterable[str]) -> None:
        known = sorted(known)
        close = difflib.get_close_matches(name, known, n=3, cutoff=0.4)
        hint = f"did you mean {', '.join(close)}?" if close else "none is close"
        self.kind = kind
        self.name = name
        self.close_matches = close
        super().__init__(f"unknown {kind} {name!r}: {hint} (known: {', '.join(known)})")

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


class ParameterError(TwinError, ValueError):
    """A law or effect got a parameter outside its physical range."""


class SimulationError(TwinError):
    """The simulator was asked for something it cannot do (bad inputs, non-finite state)."""


class GeneratorError(TwinError):
    """A generated log cannot be made as asked (bad settings, scenario, effect or channel)."""


class WaveSimError(TwinError):
    """The wave-equation generator cannot run or write as asked (bad rig, step, sensor)."""


# What a command or a service reports as a clear error rather than a traceback: raised on
# purpose by the twin or by the data plane it builds on.
EXPECTED_ERRORS: tuple[type[Exception], ...] = (TwinError, ReplayError)
