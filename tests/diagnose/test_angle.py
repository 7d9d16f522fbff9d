"""Effects locked to the measured bit angle: the compiled loop reads the series as the
Python loop does."""

from __future__ import annotations

import numpy as np

from twin.data import model_path, rig_path
from twin.diagnose.angle import lock_to_measured_angle
from twin.diagnose.data import Series
from twin.physics.base import EFFECTS
from twin.physics.model import load_model
from twin.rig import load_rig
from twin.sim.simulator import Drive, simulate

FIELD = load_rig(rig_path("field-5200m"))


def test_lobes_on_a_measured_angle_step_compiled_as_in_python() -> None:
    model = load_model(model_path("field-model1")).with_effect(EFFECTS.get("bit_lobes")(n=3, a=0.2))
    t = np.linspace(0.0, 20.0, 1001)
    # a bit angle unlike the simulated one: steady at 1.5 rad/s with a slow swing
    phi = Series(t_s=t, y=1.5 * t + 2.0 * np.sin(0.7 * t))
    locked = lock_to_measured_angle(model, phi)
    drive = Drive.constant(120.0, 244.2e3)
    runs = [simulate(FIELD, locked, drive, duration_s=20.0, compiled=c) for c in (True, False)]
    free = simulate(FIELD, model, drive, duration_s=20.0)
    np.testing.assert_allclose(runs[0].wob_n, runs[1].wob_n, rtol=1e-9)
    np.testing.assert_allclose(runs[0].omega_bit_rad_s, runs[1].omega_bit_rad_s, atol=1e-9)
    # the lobes follow the measured angle, not the simulated one
    expected = 244.2e3 * (1.0 + 0.2 * np.sin(3.0 * np.interp(runs[0].t_s, t, phi.y)))
    np.testing.assert_allclose(runs[0].wob_n[1:], expected[:-1], rtol=1e-9)
    assert np.max(np.abs(free.wob_n - runs[0].wob_n)) > 1e4
