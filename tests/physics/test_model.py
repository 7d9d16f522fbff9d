"""Model descriptions: parsing, errors naming file/key/value, immutable edits, round trip."""

from __future__ import annotations

import pytest

from twin.data import model_path
from twin.errors import ConfigError
from twin.physics.base import EFFECTS
from twin.physics.model import load_model, parse_model

BASE = """
top_boundary: setpoint
bit_rock: {law: coulomb, params: {mu_static: 0.6, mu_kinetic: 0.3}}
effects:
  - {name: stribeck, params: {delta_mu: 0.2, omega_s: 1.5}}
"""


def test_round_trip_through_yaml_text() -> None:
    model = parse_model(BASE, "base.yaml")
    again = parse_model(model.yaml_text(), "again.yaml")
    assert again.law == model.law
    assert again.effects == model.effects
    assert again.top_boundary == "setpoint"


def test_with_effect_returns_a_new_model() -> None:
    model = parse_model(BASE)
    lobes = EFFECTS.get("bit_lobes")(n=3, a=0.1)
    extended = model.with_effect(lobes)
    assert extended.effect_names() == ["stribeck", "bit_lobes"]
    assert model.effect_names() == ["stribeck"]
    assert extended.without_effect("stribeck").effect_names() == ["bit_lobes"]


@pytest.mark.parametrize(
    ("text", "key", "hint"),
    [
        (BASE.replace("law: coulomb", "law: colomb"), "bit_rock.law", "did you mean coulomb"),
        (BASE.replace("mu_static", "mu_statik"), "bit_rock.params", "did you mean mu_static"),
        (
            BASE.replace("name: stribeck", "name: stribek"),
            "effects[0].name",
            "did you mean stribeck",
        ),
        (BASE.replace("delta_mu: 0.2", "delta_mu: -0.2"), "effects[0].params", "delta_mu"),
        (BASE.replace("setpoint", "speed"), "top_boundary", "is not one of"),
        (BASE + "  - {name: stribeck}\n", "effects", "once"),
    ],
)
def test_bad_model_names_file_key_and_closest_match(text: str, key: str, hint: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_model(text, "bad-model.yaml")
    assert info.value.source == "bad-model.yaml"
    assert info.value.key == key
    assert hint in str(info.value)


def test_shipped_models_load() -> None:
    for name in ("field-model1", "field-model2"):
        model = load_model(model_path(name))
        assert model.top_boundary == "setpoint"
