"""Each bit-rock law against its source equation, worked by hand from the seed documents."""

from __future__ import annotations

import math

import numpy as np
import pytest

from replay.units import NM_PER_KLBF_FT, rpm_to_rad_s, to_si
from twin.errors import ParameterError
from twin.physics.base import BitContext
from twin.physics.laws.coulomb import Coulomb
from twin.physics.laws.dahl import Dahl
from twin.physics.laws.decaying import Decaying
from twin.physics.laws.exp_decay import ExpDecay
from twin.physics.laws.field_piecewise import FieldPiecewise
from twin.physics.laws.huang import Huang
from twin.physics.laws.real_hysteresis import RealHysteresis
from twin.physics.laws.simplified import Simplified
from twin.physics.laws.stefanski import Stefanski
from twin.physics.laws.tanh import Tanh

WOB_REF = 244.2e3


def ctx(
    omega: float, wob: float = WOB_REF, alpha: float = 0.0, radius: float = 0.108
) -> BitContext:
    return BitContext(0.0, omega, alpha, wob, 0.0, 5200.0, radius)


def tob_klbf_ft(law: FieldPiecewise, drpm: float, wob: float = WOB_REF) -> float:
    w = rpm_to_rad_s(drpm)
    return law.kinetic_torque_nm(ctx(w, wob), w, ()) / NM_PER_KLBF_FT


# --- field_piecewise (seed 000 Eq. 5) ------------------------------------------------------


def test_field_piecewise_matches_eq5_by_hand() -> None:
    law = FieldPiecewise()
    assert law.static_torque_nm(ctx(0.0), ()) / NM_PER_KLBF_FT == pytest.approx(7.7)
    # [0, 3.5]: 7.7 + 0.63*D; (3.5, 8]: 10.80 - 0.37*D; the pieces do not meet at 3.5 rpm.
    assert tob_klbf_ft(law, 3.5 - 1e-9) == pytest.approx(7.7 + 0.63 * 3.5)  # 9.905
    assert tob_klbf_ft(law, 3.5 + 1e-9) == pytest.approx(10.80 - 0.37 * 3.5)  # 9.505
    assert tob_klbf_ft(law, 8.0) == pytest.approx(7.84)
    # 8.39 - 0.068*120 + 4.5e-4*120^2 - 1e-6*120^3 = 8.39 - 8.16 + 6.48 - 1.728
    assert tob_klbf_ft(law, 120.0) == pytest.approx(4.982)
    assert tob_klbf_ft(law, -120.0) == pytest.approx(-4.982)


def test_field_piecewise_uses_exact_klbf_ft_and_holds_beyond_the_fit() -> None:
    law = FieldPiecewise()
    # The seed's 1.36 kN·m per klbf.ft is the exact 1.3558 rounded.
    assert to_si(1.0, "klbf * ft", "N * m") == pytest.approx(NM_PER_KLBF_FT)
    assert round(NM_PER_KLBF_FT / 1e3, 2) == 1.36
    # Peak 12.9 kN·m at 3.5 rpm as the seed reports (second piece).
    w = rpm_to_rad_s(3.5 + 1e-9)
    assert law.kinetic_torque_nm(ctx(w), w, ()) == pytest.approx(12.9e3, rel=2e-3)
    at_240 = 8.39 - 6.8e-2 * 240 + 4.5e-4 * 240**2 - 1e-6 * 240**3  # 4.166
    for drpm in (240.0, 300.0, 400.0, 5000.0):
        assert tob_klbf_ft(law, drpm) == pytest.approx(at_240)
    # Unbounded cubic would be negative by 320 rpm.
    assert 8.39 - 6.8e-2 * 320 + 4.5e-4 * 320**2 - 1e-6 * 320**3 < 0


def test_field_piecewise_scales_with_r_and_scale() -> None:
    law = FieldPiecewise()
    sample2_wob = 192.5e3  # seed 000: WOB of data sample 2
    r = sample2_wob / WOB_REF
    assert tob_klbf_ft(law, 120.0, sample2_wob) == pytest.approx(r * 4.982)
    scaled = FieldPiecewise(scale=1.3)
    assert tob_klbf_ft(scaled, 60.0) == pytest.approx(1.3 * tob_klbf_ft(law, 60.0))
    assert scaled.static_torque_nm(ctx(0.0), ()) == pytest.approx(1.3 * 7.7 * NM_PER_KLBF_FT)


# --- tanh (seed 000 Eq. 7, seed 002 Eq. 13/43) ---------------------------------------------


def test_tanh_defaults_are_seed_model2_in_si() -> None:
    law = Tanh()
    assert law.b0 == pytest.approx(to_si(4.17, "klbf * ft", "N * m"))
    assert law.b1 == pytest.approx(to_si(0.05, "1 / rpm", "s / rad"))
    assert law.b2 == pytest.approx(to_si(0.92, "1 / rpm", "s / rad"))
    assert law.b3 == pytest.approx(to_si(0.05, "1 / rpm**2", "s**2 / rad**2"))
    # The seed's own form, in rpm and klbf.ft, at a few speeds.
    for drpm in (0.5, 4.0, 60.0, 200.0):
        seed = 4.17 * (math.tanh(0.05 * drpm) + 0.92 * drpm / (1 + 0.05 * drpm**2))
        w = rpm_to_rad_s(drpm)
        assert law.kinetic_torque_nm(ctx(w), w, ()) == pytest.approx(seed * NM_PER_KLBF_FT)


def test_tanh_peak_is_the_seeds_12_9_knm_near_4_5_rpm() -> None:
    law = Tanh()
    drpm = np.linspace(0.01, 30.0, 30_000)
    tob = np.array([law.kinetic_torque_nm(ctx(w), w, ()) for w in rpm_to_rad_s(drpm)])
    i = int(np.argmax(tob))
    # The rational term alone peaks at 1/sqrt(b3) = 4.47 rpm; the rising tanh moves it on.
    assert 4.47 < drpm[i] < 5.5
    assert tob[i] == pytest.approx(12.9e3, rel=5e-3)


def test_tanh_has_no_stiction_and_scales_with_wob() -> None:
    law = Tanh()
    assert law.static_torque_nm(ctx(0.0), ()) == 0.0
    assert law.kinetic_torque_nm(ctx(0.0), 0.0, ()) == 0.0
    w = rpm_to_rad_s(90.0)
    half = law.kinetic_torque_nm(ctx(w, WOB_REF / 2), w, ())
    assert half == pytest.approx(0.5 * law.kinetic_torque_nm(ctx(w), w, ()))


# --- Stribeck family: coulomb, exp_decay, decaying, huang, stefanski -------------------------


def mu_of(law: object, omega: float, alpha: float = 0.0, wob: float = 1e5) -> float:
    c = ctx(omega, wob, alpha)
    return law.kinetic_torque_nm(c, omega, ()) / (wob * c.radius_m)  # type: ignore[attr-defined]


@pytest.mark.parametrize("law", [ExpDecay(), Decaying()], ids=["exp_decay", "decaying"])
def test_decaying_laws_run_from_mu_static_to_mu_kinetic(law: ExpDecay | Decaying) -> None:
    assert mu_of(law, 1e-9) == pytest.approx(law.mu_static, rel=1e-7)
    assert mu_of(law, 1e9) == pytest.approx(law.mu_kinetic, rel=1e-7)
    assert law.static_torque_nm(ctx(0.0, 1e5), ()) == pytest.approx(law.mu_static * 1e5 * 0.108)
    speeds = np.geomspace(1e-3, 30.0, 200)
    mus = [mu_of(law, w) for w in speeds]
    assert np.all(np.diff(mus) < 0)


def test_exp_decay_and_decaying_shapes() -> None:
    e, d = ExpDecay(), Decaying()
    drop = e.mu_static - e.mu_kinetic
    # One decay length 1/gamma: exp gives 1/e of the drop left, the hyperbola 1/2.
    assert mu_of(e, 1.0 / e.gamma) == pytest.approx(e.mu_kinetic + drop / math.e)
    assert mu_of(d, 1.0 / d.gamma) == pytest.approx(d.mu_kinetic + drop / 2.0)


def test_exp_decay_viscous_term() -> None:
    dry, wet = ExpDecay(), ExpDecay(c_b=0.01)  # seed 002: c_b = 0.01 N·m·s/rad at SNL
    for w in (-8.378, 0.5, 8.378):
        extra = wet.kinetic_torque_nm(ctx(w, 6672.0), w, ()) - dry.kinetic_torque_nm(
            ctx(w, 6672.0), w, ()
        )
        assert extra == pytest.approx(0.01 * w)
    assert wet.static_torque_nm(ctx(0.0), ()) == dry.static_torque_nm(ctx(0.0), ())


def test_coulomb_is_flat_while_sliding() -> None:
    law = Coulomb()
    assert [mu_of(law, w) for w in (1e-3, 1.0, 100.0)] == pytest.approx([law.mu_kinetic] * 3)
    assert mu_of(law, -1.0) == pytest.approx(-law.mu_kinetic)


def test_huang_cutting_torque_at_the_snl_rig() -> None:
    law = Huang()
    r_b, wob = 0.09525, 22266.0  # seed 002: SNL 3.75 in PDC bit, W3 = 5000 lb
    cutting = 0.5 * 2e8 * (2.0 / 3.0 * r_b) ** 2 * 4 * 7.11e-5  # Eq. 11-12: 114.7 N·m
    assert cutting == pytest.approx(114.7, abs=0.1)
    c = ctx(0.0, wob, radius=r_b)
    assert law.static_torque_nm(c, ()) == pytest.approx(cutting + 0.001 * wob * r_b)
    w = 8.378  # the seed's mean bit speed, rad/s
    friction = wob * r_b * (0.07 + (0.001 - 0.07) * math.exp(-0.04 * w))
    assert law.kinetic_torque_nm(ctx(w, wob, radius=r_b), w, ()) == pytest.approx(
        cutting + friction
    )
    assert law.kinetic_torque_nm(ctx(-w, wob, radius=r_b), -w, ()) == pytest.approx(
        -(cutting + friction)
    )
    creep = 1e-9
    assert law.kinetic_torque_nm(ctx(creep, wob, radius=r_b), creep, ()) == pytest.approx(
        law.static_torque_nm(c, ())
    )


def test_stefanski_acceleration_opens_the_loop() -> None:
    law = Stefanski()
    w = 0.5
    drop = law.mu_static - law.mu_kinetic
    for a in (2.0, 40.0, 900.0):
        g = math.exp(-law.alpha1 * w / (a + law.alpha2))
        assert mu_of(law, w, a) == pytest.approx(law.mu_kinetic + drop * g)
        assert mu_of(law, w, -a) == pytest.approx(law.mu_kinetic - drop * g)
    assert mu_of(law, w, 0.0) == pytest.approx(law.mu_kinetic)
    # Accelerating away from rest starts at the static coefficient.
    assert mu_of(law, 1e-9, 10.0) == pytest.approx(law.mu_static, rel=1e-6)


# --- simplified (seed 001) -----------------------------------------------------------------


def test_simplified_peaks_at_k() -> None:
    law = Simplified()
    peak = law.mu * 1e5 * 0.108
    assert law.kinetic_torque_nm(ctx(law.k, 1e5), law.k, ()) == pytest.approx(peak)
    for w in (0.1, 2.0, 30.0):
        expected = peak * 2 * law.k * w / (w**2 + law.k**2)
        assert law.kinetic_torque_nm(ctx(w, 1e5), w, ()) == pytest.approx(expected)
    assert law.static_torque_nm(ctx(0.0), ()) == 0.0


# --- dahl (seed 003 Eq. 4-5) ---------------------------------------------------------------


def slide(law: Dahl, speeds: list[float], dt: float, wob: float = 1e5) -> float:
    z = law.initial_state()
    omega = 0.0
    for w in speeds:
        z = law.advance(ctx(omega, wob), w, z, dt)
        omega = w
    return z[0]


def test_dahl_approaches_tc_under_steady_sliding() -> None:
    law = Dahl()
    tc = law.static_torque_nm(ctx(0.0, 1e5), (0.0,))
    assert tc == pytest.approx(0.35 * 1e5 * 0.108)
    # 2 rad of travel at 2 rad/s: T = Tc*(1 - exp(-sigma0*phi)) from the ramp's start.
    t = slide(law, [2.0] * 1000, 1e-3)
    assert t == pytest.approx(tc, rel=1e-12)
    assert abs(t) <= tc
    assert slide(law, [-2.0] * 1000, 1e-3) == pytest.approx(-tc, rel=1e-12)
    # Kinetic torque is the friction state, at any speed.
    assert law.kinetic_torque_nm(ctx(3.0, 1e5), 3.0, (0.4 * tc,)) == pytest.approx(0.4 * tc)


def test_dahl_advance_is_exact_in_the_travelled_angle() -> None:
    law = Dahl(sigma0=5.0)
    tc = law.static_torque_nm(ctx(0.0, 1e5), (0.0,))
    # Same 0.1 rad at constant speed, in 1 step or 100: the same torque, as the closed form.
    phi = 0.1
    coarse = law.advance(ctx(1.0, 1e5), 1.0, (0.0,), phi)[0]
    fine = slide(law, [1.0] * 100, phi / 100)
    start = law.advance(ctx(0.0, 1e5), 1.0, (0.0,), phi / 100)[0]  # first ramp 0 -> 1
    assert coarse == pytest.approx(tc * (1 - math.exp(-5.0 * phi)))
    assert fine == pytest.approx(tc - (tc - start) * math.exp(-5.0 * phi * 99 / 100))
    # A step whose speed ramp reverses: forward a quarter of dt*|w0|, then back.
    z0 = (0.2 * tc,)
    dt = 0.4
    after = law.advance(ctx(1.0, 1e5), -1.0, z0, dt)[0]
    forward = tc + (z0[0] - tc) * math.exp(-5.0 * 0.25 * dt)
    expected = -tc + (forward + tc) * math.exp(-5.0 * 0.25 * dt)
    assert after == pytest.approx(expected)


def test_dahl_state_follows_a_drop_in_wob() -> None:
    law = Dahl()
    tc_high = law.static_torque_nm(ctx(0.0, 2e5), (0.0,))
    z = (0.9 * tc_high,)
    low = ctx(0.0, 0.5e5)
    tc_low = law.static_torque_nm(low, z)
    assert law.kinetic_torque_nm(low, 0.0, z) == pytest.approx(tc_low)
    assert law.advance(low, 0.0, z, 1e-3)[0] == pytest.approx(tc_low)


# --- real_hysteresis (seed 002 Eq. 44-45) --------------------------------------------------


def test_real_hysteresis_acceleration_scales_the_rational_term_by_one_plus_minus_beta1() -> None:
    law = RealHysteresis()
    wob, r_b = 570.0, 0.091
    b0 = r_b * law.mu * wob
    for w in (0.5, 5.0, 15.0, -5.0):
        base = b0 * math.tanh(law.b1 * w)

        def rational(alpha: float, w: float = w, base: float = base) -> float:
            return law.kinetic_torque_nm(ctx(w, wob, alpha, r_b), w, ()) - base

        forward = math.copysign(1e4, w)  # speeding up in the direction of motion
        assert rational(forward) == pytest.approx((1 + law.beta1) * rational(0.0))
        assert rational(-forward) == pytest.approx((1 - law.beta1) * rational(0.0))
        x = abs(w)
        plain = b0 * law.b2 * x**law.b4 * math.copysign(1, w) / (1 + law.b3 * x**law.b5)
        assert rational(0.0) == pytest.approx(plain)


def test_real_hysteresis_defaults_give_a_ufrj_like_curve() -> None:
    """UFRJ run (shared/data/ufrj/README.md): TOB 0.5-4 N·m at WOB about 340-740 N, falling
    with speed up to about 200 rpm."""
    law = RealHysteresis()
    speeds = np.linspace(0.3, 21.0, 100)
    for wob in (340.0, 570.0, 740.0):
        tob = np.array([law.kinetic_torque_nm(ctx(w, wob, 0.0, 0.091), w, ()) for w in speeds])
        assert np.all((tob > 0.5) & (tob < 4.0))
    tob = [law.kinetic_torque_nm(ctx(w, 570.0, 0.0, 0.091), w, ()) for w in (2.0, 10.0, 20.0)]
    assert tob[0] > tob[1] > tob[2]


def test_real_hysteresis_breakaway_is_the_band_edge_torque() -> None:
    law = RealHysteresis()
    c = ctx(0.0, 570.0, 0.0, 0.091)
    ts = law.static_torque_nm(c, ())
    edge = law.kinetic_torque_nm(ctx(law.band, 570.0, 1e4, 0.091), law.band, ())
    assert ts == pytest.approx(edge, rel=1e-9)
    assert ts > 0.0


@pytest.mark.parametrize(
    ("cls", "params", "field"),
    [
        (RealHysteresis, {"beta1": 0.999}, None),
        (RealHysteresis, {"beta1": -1.0}, "beta1"),
        (RealHysteresis, {"b4": 2.0, "b5": 1.0}, "b5"),
        (Huang, {"mu_static": 0.1, "mu_kinetic": 0.05}, None),
        (Huang, {"blades": 3.5}, "blades"),
        (ExpDecay, {"mu_static": 0.3, "mu_kinetic": 0.31}, "mu_static"),
    ],
)
def test_parameter_limits(cls: type, params: dict[str, float], field: str | None) -> None:
    if field is None:
        cls(**params)
    else:
        with pytest.raises(ParameterError, match=field):
            cls(**params)
