"""Wire intake: messages become samples on the filter's clock, in SI, of the channels the
model has."""

from __future__ import annotations

import math

import pytest

from replay import codec
from replay.units import RAD_S_PER_RPM
from twin.data import model_path, rig_path
from twin.estimate.config import FilterConfig
from twin.estimate.estimator import build_filter
from twin.estimate.intake import sample
from twin.estimate.process import ProcessModel
from twin.physics.model import load_model
from twin.rig import load_rig

T0_NS = 1_000_000_000


@pytest.fixture(scope="module")
def process() -> ProcessModel:
    chain = load_rig(rig_path("field-5200m"))
    return build_filter(chain, load_model(model_path("field-model1")), FilterConfig()).process


def test_surface_sample_in_si_with_the_set_point_as_input(process: ProcessModel) -> None:
    msg = codec.Message(
        "surface",
        T0_NS + 500_000_000,
        {"rpm": 60.0, "setpoint_rpm": 80.0, "torque_nm": 2.0e4, "wob_n": 1.5e5},
    )
    s = sample(msg, T0_NS, FilterConfig(), process)
    assert s is not None and s.stream == "surface" and s.t_s == 0.5
    assert s.u == 80.0 * RAD_S_PER_RPM
    # a set point driven top follows its input: its speed is no measurement
    assert dict(s.values) == {"surface_torque": 2.0e4}
    assert s.wob_n == 1.5e5
    no_setpoint = codec.Message("surface", T0_NS, {"rpm": 60.0, "torque_nm": 2.0e4})
    s = sample(no_setpoint, T0_NS, FilterConfig(), process)
    assert s is not None and s.u == 60.0 * RAD_S_PER_RPM and s.wob_n is None


def test_downhole_clock_is_mapped_and_can_be_withheld(process: ProcessModel) -> None:
    msg = codec.Message("downhole", T0_NS + 2_000_000_000, {"rpm": 30.0, "torque_nm": 1.0e4})
    config = FilterConfig(downhole_clock_offset_s=0.5, downhole_clock_drift_ppm=100.0)
    s = sample(msg, T0_NS, config, process)
    assert s is not None and s.u is None
    assert math.isclose(s.t_s, 1.5 / (1 + 1e-4), rel_tol=1e-15)
    assert dict(s.values) == {"bit_speed": 30.0 * RAD_S_PER_RPM, "downhole_torque": 1.0e4}
    assert sample(msg, T0_NS, FilterConfig(use_downhole=False), process) is None
    assert sample(codec.Message("truth", T0_NS, {}), T0_NS, config, process) is None
