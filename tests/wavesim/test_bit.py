"""The generator's bit laws, written apart from ``twin.physics``: the same seed equations by
two routes must give the same torques."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.physics.base import BitContext
from twin.physics.model import build_law
from twin.wavesim.bit import FieldCurve, TanhCurve, Weakened, WeakeningFriction

SPEEDS_RAD_S = np.linspace(0.05, 30.0, 200)
WOB_N = 150e3
RADIUS_M = 0.108


def _library(name: str, params: dict[str, float], omega: float) -> float:
    law = build_law(name, params)
    ctx = BitContext(0.0, omega, 0.0, WOB_N, 0.0, 5200.0, RADIUS_M)
    return float(law.kinetic_torque_nm(ctx, omega, law.initial_state()))


@pytest.mark.parametrize(
    ("curve", "name", "params"),
    [
        (FieldCurve(), "field_piecewise", {"wob_ref": 244.2e3}),
        (
            TanhCurve(),
            "tanh",
            # field-model2.yaml: the seed's b in SI (N·m, s/rad, s^2/rad^2)
            {"b0": 5653.76, "b1": 0.477465, "b2": 8.78536, "b3": 4.55945, "wob_ref": 244.2e3},
        ),
    ],
)
def test_seed_000_curves_agree_with_the_library(
    curve: object, name: str, params: dict[str, float]
) -> None:
    ours = [curve.kinetic_nm(w, WOB_N) for w in SPEEDS_RAD_S]  # type: ignore[attr-defined]
    theirs = [_library(name, params, w) for w in SPEEDS_RAD_S]
    assert ours == pytest.approx(theirs, rel=2e-4)


def test_the_field_curve_at_its_printed_points() -> None:
    # Seed 000 Eq. 5 at r = 1: a0 = 7.7 klbf.ft at rest, 10.80 - 0.37 * 5 at 5 rpm, and the
    # cubic at 100 rpm: 8.39 - 6.8 + 4.5 - 1.0 = 5.09 klbf.ft.
    f = FieldCurve()
    klbf_ft = 1355.8179483314004
    assert f.static_nm(244.2e3) == pytest.approx(7.7 * klbf_ft)
    assert f.kinetic_nm(5 * math.pi / 30, 244.2e3) == pytest.approx(8.95 * klbf_ft)
    assert f.kinetic_nm(100 * math.pi / 30, 244.2e3) == pytest.approx(5.09 * klbf_ft)
    assert f.kinetic_nm(300 * math.pi / 30, 244.2e3) == pytest.approx(
        f.kinetic_nm(240 * math.pi / 30, 244.2e3), rel=1e-12
    )


def test_weakening_adds_a_decaying_excess() -> None:
    base = WeakeningFriction(RADIUS_M, mu_s=0.5, mu_c=0.5, gamma_s_rad=0.0)
    weak = Weakened(base, delta_mu=0.1, omega_s_rad_s=2.0, radius_m=RADIUS_M)
    assert weak.static_nm(WOB_N) - base.static_nm(WOB_N) == pytest.approx(0.1 * WOB_N * RADIUS_M)
    assert weak.kinetic_nm(2.0, WOB_N) - base.kinetic_nm(2.0, WOB_N) == pytest.approx(
        0.1 * WOB_N * RADIUS_M * math.exp(-1.0)
    )
    karnopp = WeakeningFriction(RADIUS_M, mu_s=0.8, mu_c=0.5, gamma_s_rad=0.9)
    assert karnopp.kinetic_nm(1e-9, WOB_N) == pytest.approx(karnopp.static_nm(WOB_N))
    assert karnopp.kinetic_nm(50.0, WOB_N) == pytest.approx(0.5 * WOB_N * RADIUS_M, rel=1e-6)
