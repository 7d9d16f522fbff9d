"""The log of ``twin up``: the generated demo log, and the rig and model a log is run with."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from replay.mcaplog import Log, read_log
from replay.scenario import scenario_of
from replay.topics import META_RIG
from twin.data import model_path, rig_path
from twin.generator import GenerateSettings, generate
from twin.generator.scenarios import SCENARIOS
from twin.up.settings import UpError

DEMO_SCENARIO = "field"
DEMO_DURATION_S = 240.0
# The alert node learns a stick-slipping formation for about 90 s after the stick-slip
# raise (twin.alerts.formation), and again after the scenario's WOB step at half the run;
# a change between the two is one it can see.
FORMATION_AT = 0.46
FORMATION_MU_SCALE = 1.5


def demo_log(
    out_dir: Path, duration_s: float | None, seed: int, say: Callable[[str], None]
) -> Path:
    """The generated demo log in ``out_dir`` (made once per settings, then reused)."""
    duration = duration_s or DEMO_DURATION_S
    t_change = round(FORMATION_AT * duration, 1)
    path = out_dir / (
        f"{DEMO_SCENARIO}-stickslip-formation-{duration:g}s-t{t_change:g}-"
        f"x{FORMATION_MU_SCALE:g}-seed{seed}.mcap"
    )
    if path.exists():
        log = read_log(path)
        if log.complete and not log.damage:
            say(f"log: {path} (cached)")
            return path
    out_dir.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".part")
    effect = ("formation_change", {"t": t_change, "mu_scale": FORMATION_MU_SCALE})
    report = generate(
        GenerateSettings(DEMO_SCENARIO, duration_s=duration, seed=seed, effects=(effect,)),
        partial,
    )
    partial.replace(path)
    say(f"log: {path} (generated: {report.text().split(': ', 1)[1]})")
    return path


def rig_and_model(log: Log, rig: str | None, model: str | None, run_dir: Path) -> tuple[str, str]:
    """Rig and model YAML for a log: given, else its scenario's, else its rig record."""
    scenario = scenario_of(log)
    name = scenario.name if scenario is not None else ""
    sc = SCENARIOS.get(name)
    if rig is None and sc is not None:
        rig = str(rig_path(sc.rig))
    if rig is None and log.metadata.get(META_RIG, {}).get("text"):
        path = run_dir / "rig-from-log.yaml"
        path.write_text(log.metadata[META_RIG]["text"], encoding="utf-8")
        rig = str(path)
    if model is None and sc is not None:
        model = str(model_path(sc.model))
    if rig is None or model is None:
        raise UpError(
            f"{log.path}: no scenario of this package recorded in the log: give "
            + " and ".join(f"--{n} YAML" for n, v in (("rig", rig), ("model", model)) if v is None)
        )
    return rig, model
