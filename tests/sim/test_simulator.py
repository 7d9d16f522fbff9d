"""The fixed-step simulator: cross-check with solve_ivp, exact stick, robustness, boundaries."""

from __future__ import annotations

import numpy as np
import pytest

from replay.units import RAD_S_PER_RPM
from twin.data import model_path, rig_path
from twin.errors import SimulationError
from twin.physics.base import EFFECTS
from twin.physics.model import load_model, parse_model
from twin.rig import load_rig, parse_rig
from twin.sim.reference import simulate_reference
from twin.sim.simulator import Drive, Stepper, simulate

FIELD = load_rig(rig_path("field-5200m"))
MODEL1 = load_model(model_path("field-model1"))
MODEL2 = load_model(model_path("field-model2"))


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a**2)))


def stepped_drive() -> Drive:
    """120 -> 160 rpm and 100 -> 150 kN between 5 and 8 s: transients, no stick."""
    t = np.array([0.0, 5.0, 8.0, 40.0])
    return Drive.series(
        t,
        np.array([120.0, 120.0, 160.0, 160.0]) * RAD_S_PER_RPM,
        np.array([100e3, 100e3, 150e3, 150e3]),
    )


PI_MODEL = MODEL2.with_effect(EFFECTS.get("topdrive_control")(kp=20000.0, ki=2000.0))
DAMPED = MODEL1.with_effect(EFFECTS.get("mud_damping")(c_per_m=0.05))
WALL = MODEL1.with_effect(
    EFFECTS.get("borehole_friction")(
        mu=0.2, side_force_n_per_m=100.0, depth_top_m=1000.0, depth_bottom_m=4000.0
    )
)


@pytest.mark.parametrize(
    "model",
    [MODEL1, MODEL2, PI_MODEL, DAMPED, WALL],
    ids=["field_piecewise", "tanh", "pi", "mud", "wall"],
)
def test_matches_radau_reference_without_stick(model) -> None:
    drive = stepped_drive()
    ours = simulate(
        FIELD, model, drive, duration_s=30.0, dt_s=0.005, start="steady", record_every=2
    )
    ref = simulate_reference(
        FIELD,
        model,
        drive,
        duration_s=30.0,
        start="steady",
        method="Radau",
        rtol=1e-8,
        atol=1e-8,
        output_dt_s=0.01,
    )
    assert not ours.stick.any()
    assert ours.omega_bit_rad_s.std() > 0.05 * ours.omega_bit_rad_s.mean()  # real transients
    err = rms(ours.omega_bit_rad_s - ref.omega_bit_rad_s) / rms(ref.omega_bit_rad_s)
    assert err < 0.01
    torque_err = rms(ours.surface_torque_nm - ref.surface_torque_nm) / rms(ref.surface_torque_nm)
    assert torque_err < 0.01


@pytest.mark.parametrize("model", [MODEL1, PI_MODEL, DAMPED], ids=["field_piecewise", "pi", "mud"])
def test_the_reference_jacobian_is_the_derivative_of_its_ode(model, monkeypatch) -> None:
    import twin.sim.reference as reference

    real = reference.solve_ivp
    seen = {}

    def solve_ivp(fun, t_span, y0, **kw):
        seen.update(fun=fun, jac=kw["jac"], sol=real(fun, t_span, y0, **kw))
        return seen["sol"]

    monkeypatch.setattr(reference, "solve_ivp", solve_ivp)
    eps = 0.01
    simulate_reference(
        FIELD,
        model,
        Drive.constant(120.0, 244.2e3),
        duration_s=12.0,
        start="rest",
        method="LSODA",
        rtol=1e-4,
        atol=1e-6,
        regularization_rad_s=eps,
        jacobian=True,
    )
    ib = Stepper(FIELD, model, 0.01).lin.bit_index
    t, x_end = 12.0, seen["sol"].y[:, -1]
    # at rest, creeping within the regularization and slipping (off the law's knees)
    for omega in (0.0, 0.3 * eps, -0.3 * eps, 2.0, 12.0):
        x = x_end.copy()
        x[ib] = omega
        steps = 1e-6 * np.maximum(1.0, np.abs(x))
        fd = np.column_stack(
            [
                (seen["fun"](t, x + h * e) - seen["fun"](t, x - h * e)) / (2 * h)
                for h, e in zip(steps, np.eye(x.size), strict=True)
            ]
        )
        jac = seen["jac"](t, x)
        np.testing.assert_allclose(jac, fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max())


def test_the_reference_jacobian_refuses_node_torques() -> None:
    with pytest.raises(SimulationError, match="node torques"):
        simulate_reference(
            FIELD, WALL, Drive.constant(120.0, 244.2e3), duration_s=1.0, jacobian=True
        )


def test_field_model1_sticks_exactly_without_chattering() -> None:
    res = simulate(FIELD, MODEL1, Drive.constant(120.0, 244.2e3), duration_s=60.0)
    tail = res.after(30.0)
    assert tail.stick.mean() > 0.1
    # stuck means exactly at rest, held by a torque within the breakaway torque
    assert np.all(tail.omega_bit_rad_s[tail.stick] == 0.0)
    static = MODEL1.law.static_torque_nm.__self__  # the law itself
    from twin.physics.base import BitContext

    ts = static.static_torque_nm(BitContext(0, 0, 0, 244.2e3, 0, 0, FIELD.bit_radius_m), ())
    assert np.all(np.abs(tail.tob_nm[tail.stick]) <= ts * (1 + 1e-12))
    # one stick phase per stick-slip period (0.1-0.15 Hz): no chattering in and out of stick
    onsets = np.count_nonzero(np.diff(tail.stick.astype(int)) == 1)
    assert 2 <= onsets <= 5
    assert tail.omega_bit_rad_s.max() > 2 * 120 * RAD_S_PER_RPM  # spins free at 2-3x


@pytest.mark.parametrize("dt_s", [0.01, 0.002])
def test_step_size_converges_in_stick_slip(dt_s: float) -> None:
    drive = Drive.constant(120.0, 244.2e3)
    fine = simulate(FIELD, MODEL1, drive, duration_s=40.0, dt_s=0.0005, record_every=20)
    res = simulate(
        FIELD, MODEL1, drive, duration_s=40.0, dt_s=dt_s, record_every=round(0.01 / dt_s)
    )
    err = rms(res.omega_bit_rad_s - fine.omega_bit_rad_s) / (120 * RAD_S_PER_RPM)
    assert err < (0.03 if dt_s == 0.01 else 0.005)


@pytest.mark.parametrize("srpm", [30.0, 60.0, 180.0])
@pytest.mark.parametrize("wob", [20e3, 150e3, 400e3])
@pytest.mark.parametrize("start", ["rest", "steady"])
def test_no_blow_up_over_the_map_ranges(srpm: float, wob: float, start: str) -> None:
    res = simulate(
        FIELD, MODEL1, Drive.constant(srpm, wob), duration_s=20.0, dt_s=0.01, start=start
    )
    assert np.all(np.isfinite(res.omega_bit_rad_s))
    assert np.all(res.omega_bit_rad_s >= -0.5 * srpm * RAD_S_PER_RPM)
    # released wind-up: several times SRPM at low SRPM, but a bounded, physical peak
    assert res.omega_bit_rad_s.max() < 600 * RAD_S_PER_RPM


def test_steady_start_at_a_stable_point_stays_steady() -> None:
    res = simulate(FIELD, MODEL1, Drive.constant(150.0, 100e3), duration_s=20.0, start="steady")
    omega = 150.0 * RAD_S_PER_RPM
    np.testing.assert_allclose(res.omega_bit_rad_s, omega, rtol=1e-6)
    # without damping to ground the string carries exactly the torque on bit
    np.testing.assert_allclose(res.surface_torque_nm, res.tob_nm, rtol=1e-6)
    assert res.twist_rad[0] == pytest.approx(res.tob_nm[0] / FIELD.total_stiffness_nm_rad())


def test_rest_and_steady_starts_differ_where_the_map_is_bistable() -> None:
    rest = simulate(
        FIELD, MODEL1, Drive.constant(120.0, 244.2e3), duration_s=60.0, start="rest"
    ).after(40.0)
    steady = simulate(
        FIELD, MODEL1, Drive.constant(120.0, 244.2e3), duration_s=60.0, start="steady"
    ).after(40.0)
    assert rest.stick.any()
    assert steady.omega_bit_rad_s.min() > 0.5 * 120 * RAD_S_PER_RPM


TWO_INERTIA = """
name: two
lumped: {inertias: [2.0, 1.0], stiffness: [50.0], damping: [0.5], ground_damping: [0.0, 0.0]}
bit: {diameter: 0.2}
"""


def test_measured_torque_drives_the_top_drive_inertia() -> None:
    chain = parse_rig(TWO_INERTIA)
    model = parse_model("top_boundary: measured_torque\nbit_rock: {law: coulomb}")
    t = np.array([0.0, 10.0])
    drive = Drive.series(t, np.array([3.0, 3.0]), np.zeros(2))  # 3 N·m, no WOB: free spin
    res = simulate(chain, model, drive, duration_s=10.0, dt_s=0.001)
    # the chain accelerates as one body: sum J * dw/dt = T
    mean_speed = (2.0 * res.omega_top_rad_s + 1.0 * res.omega_bit_rad_s) / 3.0
    assert mean_speed[-1] == pytest.approx(3.0 * 10.0 / 3.0, rel=1e-6)
    np.testing.assert_allclose(res.motor_torque_nm, 3.0)


def test_measured_speed_follows_the_series() -> None:
    chain = parse_rig(TWO_INERTIA)
    model = parse_model("top_boundary: measured_speed\nbit_rock: {law: coulomb}")
    t = np.linspace(0.0, 5.0, 11)
    top = np.linspace(0.0, 5.0, 11)
    res = simulate(chain, model, Drive.series(t, top, np.zeros(11)), duration_s=5.0, dt_s=0.01)
    np.testing.assert_allclose(res.omega_top_rad_s, res.t_s, atol=1e-12)


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(SimulationError, match="start"):
        simulate(FIELD, MODEL1, Drive.constant(120, 1e5), duration_s=1.0, start="moving")
    with pytest.raises(SimulationError, match="WOB"):
        Drive.constant(120, -1.0)
    with pytest.raises(SimulationError, match="increasing"):
        Drive.series(np.array([0.0, 0.0]), np.zeros(2), np.zeros(2))
    torque_model = parse_model("top_boundary: measured_torque\nbit_rock: {law: coulomb}")
    with pytest.raises(SimulationError, match="motor-torque series"):
        simulate(FIELD, torque_model, Drive.constant(120, 1e5), duration_s=1.0)
    with pytest.raises(SimulationError, match=r"within \+-1000 rpm, got 1000000\.0"):
        Drive.constant(1e6, 1e5)
    with pytest.raises(SimulationError, match="at most the duration 5"):
        simulate(FIELD, MODEL1, Drive.constant(120, 1e5), duration_s=5.0, dt_s=10.0)


def test_a_run_too_large_for_memory_is_refused_before_it_allocates() -> None:
    # 1e9 s at 5 ms: 2e11 steps, far more than any memory; refused at once, not by the OS
    with pytest.raises(SimulationError, match=r"would record \d+\.\d GiB .*at most 4 GiB"):
        simulate(FIELD, MODEL1, Drive.constant(120, 1e5), duration_s=1e9)


def test_a_law_evaluated_once_gives_each_free_prediction_the_torque_of_a_fresh_one() -> None:
    """Two routes: ``bit_torque`` with the step's ``bit_law`` handed in (as the filter's
    Jacobian does) equals it evaluating the law itself, for a slipping bit, a stuck one
    that holds and a stuck one that breaks away either way."""
    from twin.sim.simulator import Stepper

    stepper = Stepper(FIELD, MODEL1, 0.005)
    slipping, _ = stepper.steady_state(120 * RAD_S_PER_RPM, 244.2e3)
    stuck = stepper.rest_state()
    b = -float(stepper.disc.g_tob[stepper.lin.bit_index])  # bit speed per N·m of TOB
    for s in (slipping, stuck):
        law = stepper.bit_law(s, 1.0, 244.2e3)
        assert (law.slip is None) == s.stuck
        for t_hold_nm in (-60e3, -5e3, 0.0, 5e3, 60e3):
            w_free = s.omega_bit_rad_s + b * t_hold_nm
            fresh = stepper.bit_torque(s, w_free, 1.0, 244.2e3)
            assert stepper.bit_torque(s, w_free, 1.0, 244.2e3, law) == fresh
    # the stuck cases cover holding and breaking away in both directions, each taking its
    # direction from the hold torque, not from the one law evaluated before it was known
    law = stepper.bit_law(stuck, 1.0, 244.2e3)
    for t_hold_nm, moves in ((-60e3, -1.0), (0.0, 0.0), (60e3, 1.0)):
        torque, w_new, _ = stepper.bit_torque(stuck, b * t_hold_nm, 1.0, 244.2e3, law)
        assert np.sign(w_new) == moves and np.sign(torque) == np.sign(t_hold_nm)
