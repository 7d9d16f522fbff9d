"""Logs with known truth: scenarios (rig, truth model, schedule, acquisition), sensor models,
and the generator that simulates a scenario and writes what its sensors see to MCAP.

It builds on the physics (``twin.sim``) and writes through the data plane (``replay``).
"""

from twin.generator.logs import (
    DEFAULT_T0_NS,
    GenerateReport,
    GenerateSettings,
    generate,
    parse_effect,
    write_simulation,
)

__all__ = [
    "DEFAULT_T0_NS",
    "GenerateReport",
    "GenerateSettings",
    "generate",
    "parse_effect",
    "write_simulation",
]
