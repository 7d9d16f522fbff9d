"""Each effect against its defining equation, then in a simulated run of the field string."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from twin.data import rig_path
from twin.errors import ParameterError, SimulationError
from twin.physics.base import EFFECTS, BitContext, State
from twin.physics.effects.axial_coupling import AxialCoupling
from twin.physics.effects.bit_lobes import BitLobes
from twin.physics.effects.borehole_friction import BoreholeFriction
from twin.physics.effects.formation_change import FormationChange
from twin.physics.effects.hysteresis import Hysteresis
from twin.physics.effects.mud_damping import MudDamping
from twin.physics.effects.sensor_delay import SensorDelay
from twin.physics.effects.stribeck import Stribeck
from twin.physics.effects.topdrive_control import TopdriveControl
from twin.physics.model import parse_model
from twin.rig import LumpedChain, load_rig, parse_rig
from twin.sim.simulator import Drive, SimResult, simulate

W0 = 1.0e5  # N
R_BIT = 0.108  # m
DT = 0.005  # s
# Coulomb friction with mu_static = mu_kinetic: no velocity weakening, so the field string
# settles into steady rotation unless an effect destabilizes it.
NEUTRAL_LAW = "{law: coulomb, params: {mu_static: 0.4, mu_kinetic: 0.4}}"
STRIBECK = "{name: stribeck, params: {delta_mu: 0.2, omega_s: 2.0}}"
T_KINETIC = 0.4 * W0 * R_BIT  # torque of the neutral law while slipping


def ctx(
    omega: float = 5.0,
    alpha: float = 0.0,
    wob: float = W0,
    phi: float = 0.0,
    t: float = 1.0,
    depth: float = 5200.0,
) -> BitContext:
    return BitContext(t, omega, alpha, wob, phi, depth, R_BIT)


@pytest.fixture(scope="module")
def chain() -> LumpedChain:
    return load_rig(rig_path("field-5200m"))


def run(
    chain: LumpedChain,
    effects: str = "[]",
    *,
    top: str = "measured_speed",
    srpm_rpm: float = 60.0,
    duration_s: float = 60.0,
    start: str = "rest",
) -> SimResult:
    model = parse_model(f"top_boundary: {top}\nbit_rock: {NEUTRAL_LAW}\neffects: {effects}\n")
    drive = Drive.constant(srpm_rpm=srpm_rpm, wob_n=W0)
    return simulate(chain, model, drive, duration_s=duration_s, dt_s=DT, start=start)


def stick_fraction(res: SimResult) -> float:
    return float(np.mean(res.stick))


# --- stribeck -----------------------------------------------------------------------------


def test_stribeck_raises_breakaway_by_delta_mu_wob_r() -> None:
    e = Stribeck(delta_mu=0.15, omega_s=1.5)
    for static in (0.0, 3000.0):
        assert e.static_torque_nm(ctx(0.0), static, ()) == pytest.approx(
            static + 0.15 * W0 * R_BIT, rel=1e-12
        )


def test_stribeck_decays_to_the_law_with_speed() -> None:
    e = Stribeck(delta_mu=0.15, omega_s=1.5)
    peak = 0.15 * W0 * R_BIT
    base = 2000.0
    for w in (0.3, 1.5, 4.0):
        expected = base + peak * math.exp(-w / 1.5)
        assert e.kinetic_torque_nm(ctx(w), w, base, ()) == pytest.approx(expected, rel=1e-12)
        assert e.kinetic_torque_nm(ctx(-w), -w, -base, ()) == pytest.approx(-expected, rel=1e-12)
    fast = 60.0  # 40 Stribeck speeds: exp(-40) is nothing
    assert e.kinetic_torque_nm(ctx(fast), fast, base, ()) == pytest.approx(base, rel=1e-12)
    # continuous with the breakaway torque at rest
    assert e.kinetic_torque_nm(ctx(1e-9), 1e-9, base, ()) == pytest.approx(base + peak)


def test_stribeck_turns_steady_drilling_into_stick_slip(chain: LumpedChain) -> None:
    plain = run(chain).after(40.0)
    weakening = run(chain, f"[{STRIBECK}]").after(40.0)
    assert stick_fraction(plain) == 0.0
    assert float(np.min(plain.omega_bit_rad_s)) > 1.0
    assert stick_fraction(weakening) > 0.05


# --- hysteresis ---------------------------------------------------------------------------


def test_hysteresis_raises_torque_speeding_up_and_lowers_it_slowing_down() -> None:
    e = Hysteresis(beta1=0.3, beta2=0.5, tau_s=0.02)
    base = 1000.0
    for a in (2.0, 40.0):
        up = 1.0 + 0.3 * math.tanh(0.5 * a)
        down = 1.0 - 0.3 * math.tanh(0.5 * a)
        c = ctx(4.0)
        assert e.kinetic_torque_nm(c, 4.0, base, (a,)) == pytest.approx(base * up, rel=1e-12)
        assert e.kinetic_torque_nm(c, 4.0, base, (-a,)) == pytest.approx(base * down, rel=1e-12)
        # turning backwards, speeding up means a negative acceleration
        back = ctx(-4.0)
        assert e.kinetic_torque_nm(back, -4.0, -base, (-a,)) == pytest.approx(-base * up)
    assert e.kinetic_torque_nm(ctx(4.0), 4.0, base, (0.0,)) == base
    assert e.static_torque_nm(ctx(0.0), 700.0, (30.0,)) == 700.0


def test_hysteresis_filters_the_acceleration_and_rises_with_the_step_speed() -> None:
    e = Hysteresis(beta1=0.3, beta2=0.5, tau_s=0.02)
    z: State = e.initial_state()
    z = e.advance(ctx(alpha=10.0), 5.0, z, 0.02)  # one time constant
    assert z[0] == pytest.approx(10.0 * (1.0 - math.exp(-1.0)), rel=1e-12)
    for _ in range(200):
        z = e.advance(ctx(alpha=10.0), 5.0, z, 0.005)
    assert z[0] == pytest.approx(10.0, rel=1e-9)
    # the torque of a step grows with the speed it ends at, forwards and backwards: the
    # positive slope the simulator needs to treat the term semi-implicitly
    for w in (3.0, -3.0):
        c, base = ctx(w), 1000.0 * math.copysign(1.0, w)
        lo, hi = (e.kinetic_torque_nm(c, w + d, base, (0.0,)) for d in (0.0, 1e-3))
        assert hi > lo


def test_hysteresis_opens_a_loop_in_stick_slip(chain: LumpedChain) -> None:
    def branches(res: SimResult) -> tuple[float, float]:
        w = res.omega_bit_rad_s
        dw = np.gradient(w)
        band = ~res.stick & (w > 4.0) & (w < 10.0)
        return float(np.mean(res.tob_nm[band & (dw > 0)])), float(
            np.mean(res.tob_nm[band & (dw < 0)])
        )

    up0, down0 = branches(run(chain, f"[{STRIBECK}]").after(30.0))
    loop = "{name: hysteresis, params: {beta1: 0.2, beta2: 1.0}}"
    up, down = branches(run(chain, f"[{STRIBECK}, {loop}]").after(30.0))
    assert up0 / down0 == pytest.approx(1.0, abs=0.03)
    # stick-slip accelerations (tens of rad/s^2) saturate tanh: about (1 + beta1) / (1 - beta1)
    assert up / down == pytest.approx(1.2 / 0.8, rel=0.1)


# --- bit_lobes ----------------------------------------------------------------------------


def test_bit_lobes_modulate_wob_n_times_per_revolution() -> None:
    e = BitLobes(n=3, a=0.25, phase_rad=0.4)
    phis = np.linspace(0.0, 2.0 * math.pi, 601)
    wob = np.array([e.wob_n(ctx(phi=p), ()) for p in phis])
    shifted = np.array([e.wob_n(ctx(phi=p + 2.0 * math.pi / 3), ()) for p in phis])
    half = np.array([e.wob_n(ctx(phi=p + math.pi / 3), ()) for p in phis])
    assert np.allclose(shifted, wob, rtol=1e-12)
    assert np.allclose(half - W0, -(wob - W0), rtol=1e-9)  # half a lobe on: mirrored
    assert wob.max() == pytest.approx(1.25 * W0, rel=1e-4)
    assert wob.min() == pytest.approx(0.75 * W0, rel=1e-4)
    assert float(np.mean(wob[:-1])) == pytest.approx(W0, rel=1e-12)
    assert e.wob_n(ctx(phi=0.0), ()) == pytest.approx(W0 * (1 + 0.25 * math.sin(0.4)))


def test_bit_lobes_need_a_whole_number_of_lobes() -> None:
    with pytest.raises(ParameterError, match="whole number"):
        BitLobes(n=2.5)  # type: ignore[arg-type]


def modulation(signal: np.ndarray, phi: np.ndarray, n: int) -> tuple[float, float]:
    """Mean and relative amplitude of the n-per-revolution component of ``signal``."""
    basis = np.column_stack([np.ones_like(phi), np.sin(n * phi), np.cos(n * phi)])
    coef = np.linalg.lstsq(basis, signal, rcond=None)[0]
    return float(coef[0]), float(math.hypot(coef[1], coef[2]) / coef[0])


def test_bit_lobes_modulate_wob_and_torque_in_a_run(chain: LumpedChain) -> None:
    lobes = "{name: bit_lobes, params: {n: 3, a: 0.2, phase_rad: 0.5}}"
    res = run(chain, f"[{lobes}]", srpm_rpm=120.0, duration_s=40.0).after(20.0)
    assert stick_fraction(res) == 0.0
    phi = res.phi_bit_rad
    mean_wob, a_wob = modulation(res.wob_n, phi, 3)
    mean_tob, a_tob = modulation(res.tob_nm, phi, 3)
    assert mean_wob == pytest.approx(W0, rel=1e-3)
    assert a_wob == pytest.approx(0.2, rel=0.03)
    # the torque follows through the law, which scales with WOB
    assert mean_tob == pytest.approx(T_KINETIC, rel=1e-3)
    assert a_tob == pytest.approx(0.2, rel=0.03)
    for other in (2, 4):
        assert modulation(res.wob_n, phi, other)[1] < 0.01


# --- borehole_friction --------------------------------------------------------------------


def test_borehole_friction_spreads_the_side_force_over_its_interval(chain: LumpedChain) -> None:
    depth = chain.node_depth_m
    e = BoreholeFriction(side_force_n_per_m=80.0, depth_top_m=1234.0, depth_bottom_m=2345.0)
    shares = e.normal_forces_n(chain)
    assert shares.shape == (chain.n_nodes,)
    assert shares.sum() == pytest.approx(80.0 * (2345.0 - 1234.0), rel=1e-12)
    # a node carries force only if its half-elements reach into the interval
    near = (depth > 1234.0 - 51.0) & (depth < 2345.0 + 51.0)
    assert np.all(shares[~near] == 0.0)
    inside = (depth > 1300.0) & (depth < 2300.0)
    assert np.allclose(shares[inside], 80.0 * np.diff(depth)[0], rtol=1e-12)  # whole elements
    # an interval reaching past the bit is cut at the bit; one below it carries nothing
    deep = BoreholeFriction(side_force_n_per_m=80.0, depth_top_m=5000.0, depth_bottom_m=9000.0)
    assert deep.normal_forces_n(chain).sum() == pytest.approx(80.0 * (depth[-1] - 5000.0))
    below = BoreholeFriction(depth_top_m=6000.0, depth_bottom_m=7000.0)
    assert np.all(below.normal_forces_n(chain) == 0.0)


def test_borehole_friction_torque_is_odd_and_saturates(chain: LumpedChain) -> None:
    e = BoreholeFriction(mu=0.3, side_force_n_per_m=80.0, r_contact_m=0.07, w_reg=0.5)
    bound = e.bind(chain)
    peak = 0.3 * 0.07 * e.normal_forces_n(chain)
    rng = np.random.default_rng(3)
    omega = rng.uniform(-20.0, 20.0, chain.n_nodes)
    torque = bound.node_torques_nm(0.0, omega, ())
    assert np.allclose(torque, peak * np.tanh(omega / 0.5), rtol=1e-12)
    assert np.allclose(bound.node_torques_nm(0.0, -omega, ()), -torque, rtol=1e-12)
    fast = bound.node_torques_nm(0.0, np.full(chain.n_nodes, 50.0), ())
    assert np.allclose(fast, peak, rtol=1e-12)
    assert np.all(bound.node_torques_nm(0.0, np.zeros(chain.n_nodes), ()) == 0.0)


def test_borehole_friction_binding_keeps_the_effect_unchanged(chain: LumpedChain) -> None:
    e = BoreholeFriction(mu=0.3)
    bound = e.bind(chain)
    assert bound.params() == e.params()
    assert bound.name == "borehole_friction"
    assert bound.overrides("node_torques_nm")
    assert e == BoreholeFriction(mu=0.3)  # the unbound effect is still a plain parameter set
    with pytest.raises(SimulationError, match="bind"):
        e.node_torques_nm(0.0, np.zeros(chain.n_nodes), ())
    lab = parse_rig(
        "name: lab\nlumped: {inertias: [1.0, 0.5, 0.2], stiffness: [10.0, 10.0]}\n"
        "bit: {diameter: 0.1, depth: 2.0}\n"
    )
    rebound = bound.bind(lab)
    assert rebound.node_torques_nm(0.0, np.ones(3), ()).shape == (3,)
    with pytest.raises(SimulationError, match="3 node speeds"):
        bound.node_torques_nm(0.0, np.ones(3), ())


def test_borehole_friction_adds_its_torque_to_the_surface_torque(chain: LumpedChain) -> None:
    wall = (
        "{name: borehole_friction, params: {mu: 0.25, side_force_n_per_m: 60.0, "
        "depth_top_m: 1000.0, depth_bottom_m: 3000.0, r_contact_m: 0.07}}"
    )
    res = run(chain, f"[{wall}]", srpm_rpm=120.0, duration_s=20.0, start="steady").after(10.0)
    added = res.surface_torque_nm - res.tob_nm
    # steady rotation at 12.6 rad/s >> w_reg: every share at its full Coulomb torque
    assert float(np.mean(added)) == pytest.approx(0.25 * 60.0 * 2000.0 * 0.07, rel=1e-3)
    assert float(np.mean(res.tob_nm)) == pytest.approx(T_KINETIC, rel=1e-6)


# --- topdrive_control ---------------------------------------------------------------------


def test_topdrive_control_gives_the_model_its_pi_gains() -> None:
    assert TopdriveControl(kp=800.0, ki=90.0).top_drive_pi() == (800.0, 90.0)
    model = parse_model(
        "top_boundary: setpoint\nbit_rock: {law: coulomb}\n"
        "effects: [{name: topdrive_control, params: {kp: 800.0, ki: 90.0}}]\n"
    )
    assert model.top_drive_pi() == (800.0, 90.0)


def test_soft_topdrive_control_lets_the_top_move_and_cures_stick_slip(chain: LumpedChain) -> None:
    ideal = run(chain, f"[{STRIBECK}]", top="setpoint").after(30.0)
    # kp near the pipe impedance (about 465 N·m·s/rad) absorbs the torsional waves
    soft_pi = "{name: topdrive_control, params: {kp: 465.0, ki: 50.0}}"
    soft = run(chain, f"[{STRIBECK}, {soft_pi}]", top="setpoint").after(30.0)
    assert float(np.std(ideal.omega_top_rad_s)) < 1e-9
    assert stick_fraction(ideal) > 0.05
    assert float(np.std(soft.omega_top_rad_s)) > 0.2
    assert stick_fraction(soft) == 0.0
    assert float(np.std(soft.omega_bit_rad_s)) < 0.3 * float(np.std(ideal.omega_bit_rad_s))


# --- mud_damping --------------------------------------------------------------------------


def test_mud_damping_coefficient_is_per_metre_of_interval(chain: LumpedChain) -> None:
    e = MudDamping(c_per_m=0.02, depth_top_m=700.0, depth_bottom_m=4321.0)
    c = e.ground_damping_nms_rad(chain)
    assert c.shape == (chain.n_nodes,)
    assert c.sum() == pytest.approx(0.02 * (4321.0 - 700.0), rel=1e-12)
    assert np.all(c[chain.node_depth_m < 600.0] == 0.0)
    assert np.all(c[chain.node_depth_m > 4400.0] == 0.0)
    whole = MudDamping(c_per_m=0.02).ground_damping_nms_rad(chain)
    assert whole.sum() == pytest.approx(0.02 * chain.bit_depth_m, rel=1e-12)


def test_mud_damping_default_is_laminar_couette_flow() -> None:
    mu, r_p, r_h = 30e-3, 0.070, 0.108  # seed 004 Table C1 viscosity, seed 000 pipe and bit
    couette = 4.0 * math.pi * mu * r_p**2 * r_h**2 / (r_h**2 - r_p**2)
    assert MudDamping().c_per_m == pytest.approx(couette, rel=0.02)


def test_mud_damping_resists_rotation_and_calms_the_bit(chain: LumpedChain) -> None:
    mud = (
        "{name: mud_damping, params: {c_per_m: 0.05, depth_top_m: 1000.0, depth_bottom_m: 3000.0}}"
    )
    steady = run(chain, f"[{mud}]", srpm_rpm=120.0, duration_s=20.0, start="steady").after(10.0)
    added = steady.surface_torque_nm - steady.tob_nm
    omega = 120.0 * 2.0 * math.pi / 60.0
    assert float(np.mean(added)) == pytest.approx(0.05 * 2000.0 * omega, rel=1e-3)
    plain = run(chain).after(30.0)
    damped = run(chain, f"[{mud}]").after(30.0)
    assert float(np.var(damped.omega_bit_rad_s)) < 0.25 * float(np.var(plain.omega_bit_rad_s))


# --- formation_change ---------------------------------------------------------------------


def test_formation_change_scales_torque_after_its_time() -> None:
    e = FormationChange(t=40.0, mu_scale=1.6, transition_s=2.0)
    for t, scale in ((10.0, 1.0), (39.99, 1.0), (40.0, 1.0), (41.0, 1.3), (42.0, 1.6), (99.0, 1.6)):
        c = ctx(t=t)
        assert e.static_torque_nm(c, 1000.0, ()) == pytest.approx(1000.0 * scale, rel=1e-12)
        assert e.kinetic_torque_nm(c, 5.0, 500.0, ()) == pytest.approx(500.0 * scale, rel=1e-12)
    step = FormationChange(t=40.0, mu_scale=0.7, transition_s=0.0)
    assert step.scale(ctx(t=39.999)) == 1.0
    assert step.scale(ctx(t=40.0)) == pytest.approx(0.7)


def test_formation_change_waits_for_the_bit_to_reach_its_depth() -> None:
    e = FormationChange(t=0.0, mu_scale=2.0, depth_m=3000.0, transition_s=0.0)
    assert e.scale(ctx(t=100.0, depth=2999.0)) == 1.0
    assert e.scale(ctx(t=100.0, depth=3000.0)) == 2.0


def test_formation_change_raises_torque_on_bit_in_a_run(chain: LumpedChain) -> None:
    change = "{name: formation_change, params: {t: 30.0, mu_scale: 1.5, transition_s: 0.5}}"
    res = run(chain, f"[{change}]", srpm_rpm=120.0, duration_s=50.0)
    before = res.tob_nm[(res.t_s > 20.0) & (res.t_s < 30.0)]
    after = res.tob_nm[res.t_s > 35.0]
    assert float(np.mean(before)) == pytest.approx(T_KINETIC, rel=1e-3)
    assert float(np.mean(after)) == pytest.approx(1.5 * T_KINETIC, rel=1e-3)


# --- sensor_delay -------------------------------------------------------------------------


def step_channels(t: np.ndarray) -> dict[str, np.ndarray]:
    step = np.where(t >= 1.0, 1.0, 0.0)
    return {"omega_bit_rad_s": step, "tob_nm": 500.0 * step, "wob_n": np.full_like(t, W0)}


def test_sensor_delay_shifts_a_step() -> None:
    t = np.arange(0.0, 3.0, 0.001)
    out = SensorDelay(delay_s=0.25, window_s=0.0).sensor_transform(t, step_channels(t))
    assert set(out) == {"omega_bit_rad_s", "tob_nm", "wob_n"}
    assert all(v.shape == t.shape for v in out.values())
    w = out["omega_bit_rad_s"]
    # the channel is the linear interpolant of its samples: its step rises over 1 ms
    assert np.allclose(w[t < 1.2489], 0.0, atol=1e-9)
    assert np.allclose(w[t > 1.2501], 1.0, atol=1e-9)
    assert np.allclose(out["wob_n"], W0)


def test_sensor_delay_averages_a_step_into_a_ramp() -> None:
    t = np.sort(np.random.default_rng(5).uniform(0.0, 3.0, 4000))  # uneven stamps
    t[0] = 0.0
    out = SensorDelay(delay_s=0.1, window_s=0.4).sensor_transform(t, step_channels(t))
    w = out["omega_bit_rad_s"]
    assert np.allclose(w[t < 1.099], 0.0, atol=1e-9)
    assert np.allclose(w[t > 1.502], 1.0, atol=1e-9)
    ramp = (t > 1.12) & (t < 1.48)
    # the channel is the interpolant of the samples; its step is as sharp as their spacing
    assert np.allclose(w[ramp], (t[ramp] - 1.1) / 0.4, atol=0.01)
    assert np.allclose(out["tob_nm"], 500.0 * w)


def test_sensor_delay_refuses_bad_time_stamps() -> None:
    e = SensorDelay()
    with pytest.raises(SimulationError, match="strictly increasing"):
        e.sensor_transform(np.array([0.0, 0.2, 0.1]), {"wob_n": np.zeros(3)})
    with pytest.raises(SimulationError, match="wob_n"):
        e.sensor_transform(np.array([0.0, 0.1, 0.2]), {"wob_n": np.zeros(4)})


def test_sensor_delay_lags_the_downhole_channels_of_a_run(chain: LumpedChain) -> None:
    res = run(chain, f"[{STRIBECK}]", duration_s=40.0)
    keys = ("omega_bit_rad_s", "downhole_torque_nm", "wob_n", "tob_nm")
    model = parse_model(
        f"bit_rock: {NEUTRAL_LAW}\n"
        "effects: [{name: sensor_delay, params: {delay_s: 0.3, window_s: 0.2}}]\n"
    )
    sensed = model.sense_downhole(res.t_s, {k: getattr(res, k) for k in keys})
    assert set(sensed) == set(keys)
    keep = res.t_s > 10.0  # past the start from rest
    true_w, seen_w = res.omega_bit_rad_s[keep], sensed["omega_bit_rad_s"][keep]
    lags = np.arange(0, 200)  # samples
    score = [float(np.corrcoef(true_w[: true_w.size - k], seen_w[k:])[0, 1]) for k in lags]
    assert lags[int(np.argmax(score))] * DT == pytest.approx(0.4, abs=2 * DT)


# --- axial_coupling -----------------------------------------------------------------------


def drive_axial(e: AxialCoupling, omegas: np.ndarray, dt_s: float) -> np.ndarray:
    """WOB / W0 the effect reports at the start of every step of a prescribed bit speed."""
    z = e.initial_state()
    ratio = np.empty(omegas.size)
    prev = float(omegas[0])
    for k, w in enumerate(omegas):
        ratio[k] = e.wob_n(ctx(omega=prev), z) / W0
        z = e.advance(ctx(omega=float(w), alpha=(w - prev) / dt_s), float(w), z, dt_s)
        assert all(math.isfinite(v) for v in z)
        prev = float(w)
    return ratio


def test_axial_coupling_keeps_steady_drilling() -> None:
    e = AxialCoupling()
    z: State = (1.0, 12.0)  # eps = 1, nu = w: steady cutting at 12 rad/s
    for _ in range(1000):
        z = e.advance(ctx(omega=12.0), 12.0, z, DT)
    assert z == pytest.approx((1.0, 12.0), rel=1e-12)
    assert e.wob_n(ctx(omega=12.0), z) == pytest.approx(W0, rel=1e-12)
    assert e.wob_n(ctx(omega=0.0), e.initial_state()) == W0  # at rest on the rock


def test_axial_coupling_wob_peaks_when_the_bit_stops_cutting() -> None:
    """From steady cutting at w0 the bit stops turning: the rock no longer recedes, the bit
    runs on into it and the contact spring takes its momentum, W_peak = W0 + v0 sqrt(k m)."""
    e = AxialCoupling(mass_kg=4e4, stiffness_n_m=2.23e9, damping_ns_m=0.0, cutting_n_m=1e8)
    w0 = 12.0
    z: State = (1.0, w0)
    peak = 0.0
    for _ in range(400):
        z = e.advance(ctx(omega=0.0), 0.0, z, 1e-4)
        peak = max(peak, e.wob_n(ctx(omega=0.0), z))
    v0 = w0 * W0 / (2.0 * math.pi * 1e8)  # ROP of steady cutting, m/s
    assert peak == pytest.approx(W0 + v0 * math.sqrt(2.23e9 * 4e4), rel=0.01)


def test_axial_coupling_stays_bounded_through_bounce_and_long_steps() -> None:
    e = AxialCoupling()
    rng = np.random.default_rng(9)
    speeds = np.where(rng.random(4000) < 0.2, 0.0, rng.uniform(-5.0, 300.0, 4000))
    for dt in (1e-4, 0.05):  # from well below to far above the axial period (27 ms)
        ratio = drive_axial(e, speeds, dt)
        assert np.all((ratio >= 0.0) & (ratio < 10.0))
        # a stop from fast cutting overshoots enough to lift the bit off the rock
        z: State = (1.0, 300.0)
        seen = []
        for _ in range(round(0.5 / dt)):
            z = e.advance(ctx(omega=0.0), 0.0, z, dt)
            seen.append(e.wob_n(ctx(omega=0.0), z) / W0)
        assert min(seen) == 0.0
        assert 2.0 < max(seen) < 10.0


def test_axial_coupling_mean_wob_is_the_hook_load_wob() -> None:
    """Stick-slip-like speed: WOB fluctuates, and its mean is W0 (m nu' = W0 - WOB)."""
    e = AxialCoupling(mass_kg=1e5, stiffness_n_m=2e6, damping_ns_m=2e4, cutting_n_m=1e7)
    t = np.arange(0.0, 120.0, DT)
    speeds = np.clip(12.0 * (1.0 + 1.3 * np.sin(2.0 * math.pi * 0.2 * t)), 0.0, None)
    ratio = drive_axial(e, speeds, DT)
    steady = ratio[t > 20.0]
    assert float(np.std(steady)) > 0.02
    assert float(np.mean(steady)) == pytest.approx(1.0, abs=1e-3)


def test_axial_coupling_slowing_bit_raises_wob_in_a_run(chain: LumpedChain) -> None:
    e = AxialCoupling()
    res = run(chain, f"[{STRIBECK}, {{name: axial_coupling}}]").after(30.0)
    assert stick_fraction(res) > 0.05
    assert np.all(np.isfinite(res.wob_n))
    assert float(np.mean(res.wob_n)) == pytest.approx(W0, rel=1e-4)
    # quasi-statically the bit's axial inertia lags the cut: W - W0 = -W0 m w' / (2 pi K_d)
    decel = -np.gradient(res.omega_bit_rad_s, res.t_s)
    dev = res.wob_n - W0
    assert float(np.corrcoef(decel, dev)[0, 1]) > 0.8
    slope = float(np.polyfit(decel, dev, 1)[0])
    assert slope == pytest.approx(W0 * e.mass_kg / (2.0 * math.pi * e.cutting_n_m), rel=0.3)


# --- all effects --------------------------------------------------------------------------

EXPECTED = {
    "axial_coupling",
    "bit_lobes",
    "borehole_friction",
    "formation_change",
    "hysteresis",
    "mud_damping",
    "sensor_delay",
    "stribeck",
    "topdrive_control",
}


def test_every_effect_is_registered_and_loads_from_a_model_file() -> None:
    assert set(EFFECTS.names()) >= EXPECTED
    entries = ", ".join(f"{{name: {n}}}" for n in sorted(EXPECTED))
    model = parse_model(f"top_boundary: setpoint\nbit_rock: {{law: coulomb}}\neffects: [{entries}]")
    assert sorted(model.effect_names()) == sorted(EXPECTED)
    again = parse_model(model.yaml_text())
    assert again.effects == model.effects


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_every_effect_runs_in_the_simulator_with_its_defaults(
    name: str, chain: LumpedChain
) -> None:
    res = run(chain, f"[{{name: {name}}}]", top="setpoint", duration_s=5.0, start="steady")
    assert name in res.effects_active
    for channel in (res.omega_bit_rad_s, res.tob_nm, res.wob_n, res.surface_torque_nm):
        assert np.all(np.isfinite(channel))


def test_effects_are_immutable() -> None:
    e: Any = Stribeck()
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.delta_mu = 0.5
