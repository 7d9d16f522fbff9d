"""The contract every registered bit-rock law and effect keeps; new ones join automatically.

Mirror symmetry: turning the other way (speed, acceleration and a law's memory negated)
negates every torque. A law's memory is torque-like, so it is negated too; an effect's memory
is not (it may be an axial position), so effects are checked from their initial state.
"""

from __future__ import annotations

import dataclasses
import math
import re
from importlib.resources import files
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import twin.physics.effects  # registers the effects
import twin.physics.laws  # noqa: F401  (registers the laws)
from twin.errors import ParameterError, UnknownNameError
from twin.physics.base import (
    EFFECTS,
    LAWS,
    BitContext,
    BitRockLaw,
    Effect,
    EffectBase,
    State,
    karnopp_torque_nm,
)
from twin.rig import load_rig

LAW_NAMES = LAWS.names()
EFFECT_NAMES = EFFECTS.names()
ALL = [("law", n) for n in LAW_NAMES] + [("effect", n) for n in EFFECT_NAMES]
REGISTRY = {"law": LAWS, "effect": EFFECTS}

SPEEDS = (0.01, 0.1, 0.5, 1.0, 3.0, 10.0, 30.0, 60.0)  # rad/s
WOBS = (1e2, 1e4, 2.442e5, 3e5)  # N
ACCELS = (-500.0, -5.0, 0.0, 5.0, 500.0)  # rad/s^2
RADII = (0.091, 0.108)  # m: UFRJ-like rig and the field bit
# No bit-rock pair has an effective friction coefficient TOB/(WOB*R_b) near 3 (rock friction
# is 0.2-1, drag bits stay below about 1.5): the ceiling for the part that scales with WOB.
MU_CEILING = 3.0


def ctx(
    omega: float, alpha: float = 0.0, wob: float = 2e5, radius: float = 0.108, phi: float = 0.7
) -> BitContext:
    return BitContext(
        t_s=1.0,
        omega_rad_s=omega,
        alpha_rad_s2=alpha,
        wob_n=wob,
        phi_rad=phi,
        depth_m=5200.0,
        radius_m=radius,
    )


def mirror(c: BitContext) -> BitContext:
    return c._replace(omega_rad_s=-c.omega_rad_s, alpha_rad_s2=-c.alpha_rad_s2)


def neg(z: State) -> State:
    return tuple(-v for v in z)


def reached_state(law: BitRockLaw, c: BitContext, steps: int = 20, dt_s: float = 1e-3) -> State:
    """Memory after sliding a little at the context's speed (the initial state if none)."""
    z = law.initial_state()
    for _ in range(steps if law.state_size else 0):
        z = law.advance(c, c.omega_rad_s, z, dt_s)
    return z


def grid() -> list[BitContext]:
    return [ctx(w, a, wob, r) for w in SPEEDS for a in ACCELS for wob in WOBS for r in RADII]


def close(a: float, b: float, scale: float) -> bool:
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b), scale) + 1e-12


# --- laws: physics -----------------------------------------------------------------------


@pytest.mark.parametrize("name", LAW_NAMES)
def test_law_is_a_bit_rock_law(name: str) -> None:
    law = LAWS.get(name)()
    assert isinstance(law, BitRockLaw)
    assert law.name == name
    assert len(law.initial_state()) == law.state_size
    assert law.stick_band_rad_s > 0


@pytest.mark.parametrize("name", LAW_NAMES)
def test_law_mirror_symmetry(name: str) -> None:
    law = LAWS.get(name)()
    for c in grid():
        z = reached_state(law, c)
        m = mirror(c)
        w = c.omega_rad_s
        tk = law.kinetic_torque_nm(c, w, z)
        assert close(law.kinetic_torque_nm(m, -w, neg(z)), -tk, abs(tk)), (c, z)
        ts = law.static_torque_nm(c, z)
        assert close(law.static_torque_nm(m, neg(z)), ts, ts), (c, z)
        if law.state_size:
            w_new = 0.8 * w
            ahead = law.advance(c, w_new, z, 2e-3)
            back = law.advance(m, -w_new, neg(z), 2e-3)
            assert all(close(b, -a, abs(a)) for a, b in zip(ahead, back, strict=True)), (c, z)


@pytest.mark.parametrize("name", LAW_NAMES)
def test_law_torque_is_bounded(name: str) -> None:
    """Finite everywhere, static >= 0, and the WOB-scaled part below MU_CEILING*WOB*R_b."""
    law = LAWS.get(name)()
    for c in [*grid(), *(ctx(w, 0.0, 2e5) for w in (1e2, 1e3, 1e4))]:
        z = reached_state(law, c)
        unloaded = c._replace(wob_n=0.0)
        ceiling = MU_CEILING * c.wob_n * c.radius_m
        tk = law.kinetic_torque_nm(c, c.omega_rad_s, z)
        ts = law.static_torque_nm(c, z)
        assert math.isfinite(tk) and math.isfinite(ts), c
        assert ts >= 0.0, c
        free_k = abs(law.kinetic_torque_nm(unloaded, c.omega_rad_s, law.initial_state()))
        free_s = law.static_torque_nm(unloaded, law.initial_state())
        if law.WOB_SCALED:
            assert free_k == 0.0 and free_s == 0.0, c
        assert abs(tk) <= ceiling + free_k, (c, tk / (c.wob_n * c.radius_m))
        assert ts <= ceiling + free_s, (c, ts / (c.wob_n * c.radius_m))


@pytest.mark.parametrize("name", LAW_NAMES)
def test_law_sticks_at_rest(name: str) -> None:
    """Karnopp form at rest: the rock holds the applied torque up to the static torque, and
    the static torque is at least what the law gives just after breakaway."""
    law = LAWS.get(name)()
    for wob in WOBS:
        for a in ACCELS:
            rest = ctx(0.0, a, wob)
            z = reached_state(law, ctx(1.0, 0.0, wob))
            ts = law.static_torque_nm(rest, z)
            assert ts >= 0.0
            for applied in (0.5 * ts, -0.5 * ts, 2.0 * ts + 1.0, -2.0 * ts - 1.0):
                held = karnopp_torque_nm(law, rest, applied, z)
                assert held == max(-ts, min(ts, applied)), (wob, a, applied)
            scale = max(abs(law.kinetic_torque_nm(ctx(w, a, wob), w, z)) for w in SPEEDS)
            creep = 1e-9
            just_moving = abs(law.kinetic_torque_nm(ctx(creep, a, wob), creep, z))
            assert just_moving <= ts + 1e-6 * scale, (wob, a, just_moving, ts)


@pytest.mark.parametrize("name", LAW_NAMES)
def test_law_scales_with_wob(name: str) -> None:
    """Torque is affine in WOB (memoryless laws); WOB-scaled laws are homogeneous in WOB
    (memory scaled alike): TOB(k*WOB, k*z) = k*TOB(WOB, z)."""
    law = LAWS.get(name)()
    for c in grid():
        z = reached_state(law, c)
        w = c.omega_rad_s

        def torques(wob: float, zz: State, c: BitContext = c, w: float = w) -> np.ndarray:
            cc = c._replace(wob_n=wob)
            return np.array([law.kinetic_torque_nm(cc, w, zz), law.static_torque_nm(cc, zz)])

        base = torques(c.wob_n, z)
        scale = float(np.max(np.abs(base)))
        if law.state_size == 0:
            curvature = torques(2 * c.wob_n, z) - 2 * base + torques(0.0, z)
            assert np.all(np.abs(curvature) <= 1e-9 * scale + 1e-9), c
        if law.WOB_SCALED:
            for k in (0.5, 2.0, 7.0):
                kz = tuple(k * v for v in z)
                assert np.allclose(torques(k * c.wob_n, kz), k * base, rtol=1e-9, atol=1e-12), c
                if law.state_size:
                    big = c._replace(wob_n=k * c.wob_n)
                    ahead = np.array(law.advance(big, 0.5 * w, kz, 2e-3))
                    ref = k * np.array(law.advance(c, 0.5 * w, z, 2e-3))
                    assert np.allclose(ahead, ref, rtol=1e-9, atol=1e-12), c


STATEFUL = [n for n in LAW_NAMES if LAWS.get(n).state_size > 0]


def run_memory(law: BitRockLaw, steps: list[tuple[float, float, float]]) -> None:
    """Advance along (speed, WOB, dt) steps; the memory stays finite and within the static
    torque of the context each step starts from."""
    z = law.initial_state()
    omega, t = 0.0, 0.0
    for w_new, wob, dt in steps:
        c = BitContext(t, omega, (w_new - omega) / dt, wob, 0.0, 5200.0, 0.108)
        z = law.advance(c, w_new, z, dt)
        assert len(z) == law.state_size
        assert all(math.isfinite(v) for v in z)
        bound = law.static_torque_nm(c, z)
        assert max(abs(v) for v in z) <= bound * (1 + 1e-12) + 1e-12, (c, z, bound)
        omega, t = w_new, t + dt


@pytest.mark.parametrize("name", STATEFUL)
@settings(max_examples=60, deadline=None)
@given(
    steps=st.lists(
        st.tuples(
            st.floats(-60.0, 60.0),
            st.floats(0.0, 3e5),
            st.floats(1e-5, 0.1),
        ),
        min_size=1,
        max_size=300,
    )
)
def test_law_memory_stays_bounded(name: str, steps: list[tuple[float, float, float]]) -> None:
    run_memory(LAWS.get(name)(), steps)


@pytest.mark.parametrize("name", STATEFUL)
def test_law_memory_stays_bounded_long_run(name: str) -> None:
    rng = np.random.default_rng(20240601)
    n = 20_000
    # Stick-slip-like speeds: slow wander, bursts, reversals and exact stops.
    speeds = np.where(rng.random(n) < 0.1, 0.0, np.cumsum(rng.normal(0.0, 1.5, n)) % 80 - 20)
    wobs = 2e5 * (1.0 + 0.5 * np.sin(np.arange(n) / 300.0))
    dts = rng.uniform(1e-4, 2e-2, n)
    run_memory(
        LAWS.get(name)(), list(zip(speeds.tolist(), wobs.tolist(), dts.tolist(), strict=True))
    )


# --- laws and effects: parameters --------------------------------------------------------


def numeric_fields(cls: Any) -> list[str]:
    defaults = cls()
    return [
        f.name
        for f in dataclasses.fields(cls)
        if isinstance(getattr(defaults, f.name), float | int)
        and not isinstance(getattr(defaults, f.name), bool)
    ]


@pytest.mark.parametrize(("kind", "name"), ALL)
def test_defaults_are_valid_and_round_trip(kind: str, name: str) -> None:
    cls = REGISTRY[kind].get(name)
    obj = cls()
    assert cls.from_params({}) == obj
    assert cls.from_params(obj.params()) == obj
    doc = (cls.__doc__ or "").strip()
    assert doc, f"{name}: no docstring"
    if kind == "law":  # every bit-rock law comes from a seed document
        assert re.search(r"seed 00\d", doc, re.IGNORECASE), f"{name}: docstring names no seed"


@pytest.mark.parametrize(("kind", "name"), ALL)
def test_invalid_parameters_are_refused(kind: str, name: str) -> None:
    cls = REGISTRY[kind].get(name)
    if cls.param_names():
        assert cls.INVALID, f"{name} lists no refused parameter set"
    for params in cls.INVALID:
        # A misspelt key would be refused as unknown and prove nothing.
        assert set(params) <= set(cls.param_names()), params
        with pytest.raises(ParameterError, match=name):
            cls.from_params(params)


@pytest.mark.parametrize(("kind", "name"), ALL)
def test_unknown_and_non_finite_parameters_are_refused(kind: str, name: str) -> None:
    cls = REGISTRY[kind].get(name)
    with pytest.raises(ParameterError, match="unknown parameter"):
        cls.from_params({"no_such_parameter": 1.0})
    for field in numeric_fields(cls):
        for bad in (math.nan, math.inf):
            with pytest.raises(ParameterError, match=field):
                cls.from_params({field: bad})


@pytest.mark.parametrize(("kind", "name"), ALL)
def test_every_parameter_has_a_physical_range_with_its_default_inside(kind: str, name: str) -> None:
    cls = REGISTRY[kind].get(name)
    if cls.__module__.startswith("twin."):  # a plug-in may leave a parameter without one
        assert set(numeric_fields(cls)) <= set(cls.RANGES), name
    defaults = cls()
    for key, rng in cls.RANGES.items():
        assert key in cls.param_names(), (name, key)
        assert rng.contains(getattr(defaults, key)), (name, key)
        assert rng.source, (name, key)
        # a value beyond a finite end is refused, naming the range
        for end, away in ((rng.hi, 1.0), (rng.lo, -1.0)):
            if math.isfinite(end):
                with pytest.raises(ParameterError, match=rf"{name}\.{key} = .* is outside"):
                    cls.from_params({key: end + away * (abs(end) + 1.0)})


def test_out_of_range_message_names_the_law_the_parameter_the_value_and_the_range() -> None:
    with pytest.raises(ParameterError) as err:
        LAWS.get("coulomb").from_params({"mu_static": 1e300})
    assert "coulomb.mu_static = 1e+300 is outside (0 .. 2]" in str(err.value)
    with pytest.raises(ParameterError) as err:
        EFFECTS.get("sensor_delay").from_params({"delay_s": 1e6})
    assert "sensor_delay.delay_s = 1e+06 is outside [0 .. 60]" in str(err.value)


def test_search_ranges_lie_inside_the_physical_ranges() -> None:
    from twin.diagnose.bounds import default_param, param_for

    for kind, name in ALL:
        cls = REGISTRY[kind].get(name)
        for key, rng in cls.RANGES.items():
            p = param_for(f"{name}.{key}", getattr(cls(), key), (0.0, 100.0), cls)
            if not rng.fit_window:
                assert rng.contains(p.lo) and rng.contains(p.hi), (name, key, p)
    # without a search range of its own, the default decade is cut to the physical range
    p = default_param("law.mu_static", 0.55, LAWS.get("coulomb").RANGES["mu_static"])
    assert (p.lo, p.hi) == (pytest.approx(0.55e-4), 2.0)


def test_unknown_law_name_suggests_the_close_one() -> None:
    with pytest.raises(UnknownNameError) as err:
        LAWS.get("colomb")
    assert "coulomb" in err.value.close_matches
    assert "coulomb" in str(err.value)


@pytest.mark.parametrize(("kind", "name"), ALL)
def test_misspelt_name_suggests_the_name(kind: str, name: str) -> None:
    with pytest.raises(UnknownNameError) as err:
        REGISTRY[kind].get(name[:-1])
    assert name in err.value.close_matches


# --- effects: whatever hooks they override -----------------------------------------------


@pytest.fixture(scope="module")
def chain() -> Any:
    return load_rig(files("twin.data") / "rigs" / "field-5200m.yaml")


@pytest.mark.parametrize("name", EFFECT_NAMES)
def test_effect_hooks_keep_the_contract(name: str, chain: Any) -> None:
    effect = EFFECTS.get(name)().bind(chain)
    assert isinstance(effect, Effect)
    assert effect.name == name
    z = effect.initial_state()
    assert len(z) == effect.state_size
    for c in grid():
        if effect.overrides("wob_n"):
            wob = effect.wob_n(c, z)
            assert math.isfinite(wob) and wob >= 0.0, c
        if effect.overrides("static_torque_nm"):
            for static in (0.0, 100.0, 1e4):
                ts = effect.static_torque_nm(c, static, z)
                assert math.isfinite(ts) and ts >= 0.0, (c, static)
                assert close(effect.static_torque_nm(mirror(c), static, z), ts, ts), (c, static)
        if effect.overrides("kinetic_torque_nm"):
            w = c.omega_rad_s
            for kinetic in (0.0, 50.0, 8e3):
                tk = effect.kinetic_torque_nm(c, w, kinetic, z)
                assert math.isfinite(tk), (c, kinetic)
                back = effect.kinetic_torque_nm(mirror(c), -w, -kinetic, z)
                assert close(back, -tk, abs(tk)), (c, kinetic)
    if effect.overrides("node_torques_nm"):
        rng = np.random.default_rng(7)
        for t in (0.0, 1.3, 40.0):
            omega = rng.uniform(-30.0, 30.0, chain.n_nodes)
            torques = effect.node_torques_nm(t, omega, z)
            assert torques.shape == (chain.n_nodes,)
            assert np.all(np.isfinite(torques))
            assert np.allclose(effect.node_torques_nm(t, -omega, z), -torques, rtol=1e-9)


EFFECTS_WITH_MEMORY = [
    n
    for n in EFFECT_NAMES
    if EFFECTS.get(n).state_size > 0 or EFFECTS.get(n).advance is not EffectBase.advance
]


@pytest.mark.parametrize("name", EFFECTS_WITH_MEMORY)
def test_effect_memory_stays_finite(name: str, chain: Any) -> None:
    effect = EFFECTS.get(name)().bind(chain)
    rng = np.random.default_rng(11)
    z = effect.initial_state()
    omega, t, phi = 0.0, 0.0, 0.0
    for _ in range(5_000):
        w_new, dt = float(rng.uniform(-10.0, 40.0)), float(rng.uniform(1e-4, 2e-2))
        phi += 0.5 * (omega + w_new) * dt
        c = BitContext(t + dt, w_new, (w_new - omega) / dt, 2e5, phi, 5200.0, 0.108)
        z = effect.advance(c, w_new, z, dt)
        assert len(z) == effect.state_size
        assert all(math.isfinite(v) for v in z)
        omega, t = w_new, t + dt
