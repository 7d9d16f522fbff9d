"""The compiled stepping loop against the Python one (the reference), law by law, effect by
effect, and what happens to a part that has no compiled form."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pytest

from replay.units import RAD_S_PER_RPM
from twin.data import model_path, rig_path
from twin.errors import SimulationError
from twin.physics.base import EFFECTS, LAWS, BitContext, EffectBase, State
from twin.physics.model import load_model, parse_model
from twin.rig import load_rig
from twin.sim import kernel
from twin.sim.simulator import LOOP_ENV, Drive, SimResult, compile_kernel, simulate

FIELD = load_rig(rig_path("field-5200m"))
MODEL1 = load_model(model_path("field-model1"))
# the relative agreement of every channel: rounding apart (sums taken in another order)
RTOL = 1e-9


def agree(compiled: SimResult, python: SimResult) -> None:
    for name, ref in python.channels().items():
        got = compiled.channels()[name].astype(float)
        ref = ref.astype(float)
        scale = max(1.0, float(np.max(np.abs(ref))))
        assert np.max(np.abs(got - ref)) <= RTOL * scale, name


def both(chain, model, drive, **kw) -> tuple[SimResult, SimResult]:
    kw = {"duration_s": 30.0, "dt_s": 0.005, **kw}
    return (
        simulate(chain, model, drive, compiled=True, **kw),
        simulate(chain, model, drive, compiled=False, **kw),
    )


def field_with(law: str, **params: float):
    return MODEL1.with_law(LAWS.get(law)(**params))


# Each law with a compiled form, at parameters that put the field string in stick-slip.
LAW_CASES = {
    "field_piecewise": MODEL1,
    "tanh": load_model(model_path("field-model2")),
    "coulomb": field_with("coulomb", mu_static=0.55, mu_kinetic=0.35),
    "decaying": field_with("decaying", gamma=2.0),
    "exp_decay": field_with("exp_decay", gamma=1.0, c_b=50.0),
    "stefanski": field_with("stefanski"),
    "huang": field_with("huang", mu_static=0.3, mu_kinetic=0.2, gamma=1.0),
    "simplified": field_with("simplified"),
}

EFFECT_CASES = {
    "stribeck": MODEL1.with_effect(EFFECTS.get("stribeck")(delta_mu=0.1, omega_s=1.0)),
    "formation_change": MODEL1.with_effect(
        EFFECTS.get("formation_change")(t=12.0, mu_scale=1.3, transition_s=0.5)
    ),
    "bit_lobes": MODEL1.with_effect(EFFECTS.get("bit_lobes")(n=3, a=0.15)),
    "borehole_friction": MODEL1.with_effect(
        EFFECTS.get("borehole_friction")(mu=0.2, depth_top_m=1000.0, depth_bottom_m=4000.0)
    ),
    "axial_coupling": MODEL1.with_effect(EFFECTS.get("axial_coupling")()),
    "soft_axial_coupling": MODEL1.with_effect(
        EFFECTS.get("axial_coupling")(stiffness_n_m=2e7, cutting_n_m=2e7, mass_kg=1e5)
    ),
    # at its defaults: a sharper switch (beta2 = 2) amplifies rounding to 1e-5 rad/s within
    # 0.2 s of the first slip, in both loops alike (the class docstring's flips)
    "hysteresis": MODEL1.with_effect(EFFECTS.get("hysteresis")()),
    "mud_damping": MODEL1.with_effect(EFFECTS.get("mud_damping")(c_per_m=0.05)),
    "topdrive_control": MODEL1.with_effect(EFFECTS.get("topdrive_control")(kp=2000.0, ki=200.0)),
    "all_at_once": MODEL1.with_effect(EFFECTS.get("stribeck")(delta_mu=0.05))
    .with_effect(EFFECTS.get("bit_lobes")(n=5, a=0.05))
    .with_effect(EFFECTS.get("formation_change")(t=15.0, mu_scale=0.8))
    .with_effect(EFFECTS.get("borehole_friction")(mu=0.1))
    .with_effect(EFFECTS.get("axial_coupling")())
    .with_effect(EFFECTS.get("hysteresis")()),
}


# Stefanski's friction feeds the bit's acceleration back into the torque, which doubles a
# rounding difference every few steps in slip (it reaches 1e-10 rad/s at 13 s, from 1e-14
# at the first breakaway at 8.5 s, in both loops alike): the comparison ends before that.
DURATION_S = {"stefanski": 12.0}


@pytest.mark.parametrize("name", sorted(LAW_CASES))
def test_every_law_with_a_form_steps_as_the_python_loop(name: str) -> None:
    drive = Drive.constant(120.0, 244.2e3)
    compiled, python = both(FIELD, LAW_CASES[name], drive, duration_s=DURATION_S.get(name, 30.0))
    agree(compiled, python)


@pytest.mark.parametrize("name", sorted(EFFECT_CASES))
def test_every_effect_with_a_form_steps_as_the_python_loop(name: str) -> None:
    compiled, python = both(FIELD, EFFECT_CASES[name], Drive.constant(120.0, 244.2e3))
    agree(compiled, python)


def test_the_field_run_sticks_and_slips_so_the_comparison_covers_both_phases() -> None:
    compiled, _ = both(FIELD, MODEL1, Drive.constant(120.0, 244.2e3))
    late = compiled.after(10.0)
    assert late.stick.mean() > 0.1
    assert late.omega_bit_rad_s.max() > 2.0 * 120.0 * RAD_S_PER_RPM


@pytest.mark.parametrize("rig", ["puc-lab", "aberdeen-lab", "snl-lab"])
def test_the_lab_rigs_step_as_the_python_loop(rig: str) -> None:
    chain = load_rig(rig_path(rig))
    model = load_model(model_path(f"{rig}-model"))
    srpm = {"puc-lab": 55.0, "aberdeen-lab": 27.0, "snl-lab": 80.0}[rig]
    wob = {"puc-lab": 50.0, "aberdeen-lab": 220.0, "snl-lab": 22e3}[rig]
    compiled, python = both(chain, model, Drive.constant(srpm, wob, ramp_s=1.0), dt_s=0.001)
    agree(compiled, python)


def test_a_measured_top_speed_and_a_steady_start_step_as_the_python_loop() -> None:
    t = np.array([0.0, 5.0, 8.0, 30.0])
    drive = Drive.series(
        t,
        np.array([120.0, 120.0, 90.0, 90.0]) * RAD_S_PER_RPM,
        np.array([150e3, 150e3, 244.2e3, 244.2e3]),
    )
    agree(*both(FIELD, MODEL1, drive, start="steady", record_every=3))


def test_a_measured_motor_torque_steps_as_the_python_loop() -> None:
    model = parse_model("top_boundary: measured_torque\nbit_rock: {law: field_piecewise}")
    t = np.array([0.0, 30.0])
    drive = Drive.series(t, np.array([15e3, 15e3]), np.array([244.2e3, 244.2e3]))
    agree(*both(FIELD, model, drive))


@dataclass(frozen=True)
class _PluginDrag(EffectBase):
    """A plug-in's kinetic hook with no compiled form (extra drag proportional to speed)."""

    name = "plugin_drag"
    c: float = 100.0

    def kinetic_torque_nm(
        self, ctx: BitContext, omega_rad_s: float, kinetic_nm: float, z: State
    ) -> float:
        return kinetic_nm + self.c * omega_rad_s


def test_a_plugin_without_a_form_steps_in_python_with_one_notice(caplog) -> None:
    model = MODEL1.with_effect(_PluginDrag())
    drive = Drive.constant(120.0, 244.2e3)
    with caplog.at_level(logging.WARNING, logger=kernel.__name__):
        first = simulate(FIELD, model, drive, duration_s=5.0)
        simulate(FIELD, model, drive, duration_s=5.0)
    notices = [r.getMessage() for r in caplog.records]
    assert notices == [
        "notice: effect plugin_drag has no compiled form; the simulator steps in Python"
    ]
    reference = simulate(FIELD, model, drive, duration_s=5.0, compiled=False)
    np.testing.assert_array_equal(first.omega_bit_rad_s, reference.omega_bit_rad_s)
    with pytest.raises(SimulationError, match="effect plugin_drag has no compiled form"):
        simulate(FIELD, model, drive, duration_s=5.0, compiled=True)


def test_a_law_with_memory_steps_in_python() -> None:
    model = MODEL1.with_law(LAWS.get("dahl")())
    program, missing = kernel.program_for(_stepper(model))
    assert program is None
    assert missing == "law dahl"
    with pytest.raises(SimulationError, match="law dahl has no compiled form"):
        simulate(FIELD, model, Drive.constant(120.0, 244.2e3), duration_s=1.0, compiled=True)


def _stepper(model):
    from twin.sim.simulator import Stepper

    return Stepper(FIELD, model, 0.005)


def test_the_cache_is_keyed_by_the_compiled_sources(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    first = kernel._cache_dir()
    assert first.parent == tmp_path / "drill-twin" / "kernels"
    source = tmp_path / "physics.py"
    source.write_text("x = 1\n")
    monkeypatch.setattr(kernel, "_compiled_sources", lambda: [source])
    before = kernel._cache_dir()
    source.write_text("x = 2\n")
    assert kernel._cache_dir() != before


def test_the_environment_can_make_every_run_step_in_python(monkeypatch) -> None:
    drive = Drive.constant(120.0, 244.2e3)
    compiled = simulate(FIELD, MODEL1, drive, duration_s=20.0, compiled=True)
    python = simulate(FIELD, MODEL1, drive, duration_s=20.0, compiled=False)
    # the loops differ by rounding, so the default's loop can be told from its output
    assert not np.array_equal(compiled.omega_bit_rad_s, python.omega_bit_rad_s)
    monkeypatch.setenv(LOOP_ENV, "python")
    chosen = simulate(FIELD, MODEL1, drive, duration_s=20.0)
    np.testing.assert_array_equal(chosen.omega_bit_rad_s, python.omega_bit_rad_s)
    # a run that chooses is not overridden
    forced = simulate(FIELD, MODEL1, drive, duration_s=20.0, compiled=True)
    np.testing.assert_array_equal(forced.omega_bit_rad_s, compiled.omega_bit_rad_s)


def test_the_warm_up_compiles_the_one_signature_every_run_uses() -> None:
    compile_kernel()
    compiled = list(kernel.run_loop.signatures)
    assert len(compiled) == 1
    # runs of other rigs, models, tops and effects find it: nothing more is compiled
    for model in (*LAW_CASES.values(), *EFFECT_CASES.values()):
        simulate(FIELD, model, Drive.constant(120.0, 244.2e3), duration_s=0.5, compiled=True)
    chain = load_rig(rig_path("puc-lab"))
    simulate(
        chain, load_model(model_path("puc-lab-model")), Drive.constant(55.0, 50.0), duration_s=0.5
    )
    assert list(kernel.run_loop.signatures) == compiled
