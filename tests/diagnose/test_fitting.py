"""The fitting engine: parameter names are checked against the rig and the model, and
values are set on new objects."""

from __future__ import annotations

import pytest

from twin.data import model_path, rig_path
from twin.diagnose import DiagnosisError
from twin.diagnose.fitting import apply, value_of
from twin.physics.model import load_model
from twin.rig import load_rig


def test_parameter_names_are_checked() -> None:
    chain = load_rig(rig_path("aberdeen-lab"))
    model = load_model(model_path("aberdeen-lab-model"))
    assert value_of("law.gamma", chain, model) == 2.0
    assert value_of("borehole_friction.mu", chain, model) == 0.3
    with pytest.raises(DiagnosisError, match="no effect 'stribeck'"):
        value_of("stribeck.delta_mu", chain, model)
    with pytest.raises(DiagnosisError, match="rig parameter"):
        value_of("rig.stiffness", chain, model)
    with pytest.raises(DiagnosisError, match="has 2 stiffness"):
        value_of("rig.stiffness.5", chain, model)
    new_chain, new_model = apply(chain, model, {"rig.stiffness.0": 6.0, "law.gamma": 3.0})
    assert new_chain.stiffness_nm_rad[0] == 6.0 and chain.stiffness_nm_rad[0] == 5.22
    assert new_model.law.params()["gamma"] == 3.0
