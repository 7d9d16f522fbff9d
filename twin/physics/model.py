"""Model description: the physics hypothesis (top boundary, bit-rock law, effects)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import twin.physics.effects
import twin.physics.laws  # noqa: F401  (registers the laws)
from twin.config import load_yaml, parse_yaml
from twin.errors import ConfigError, ParameterError, UnknownNameError
from twin.physics.base import EFFECTS, LAWS, BitRockLaw, EffectBase

TOP_BOUNDARIES = ("measured_speed", "measured_torque", "setpoint")


@dataclass(frozen=True)
class Model:
    """An immutable model: law and effects are frozen dataclasses."""

    top_boundary: str
    law: BitRockLaw
    effects: tuple[EffectBase, ...] = ()
    name: str = "model"

    def effect(self, name: str) -> EffectBase | None:
        return next((e for e in self.effects if e.name == name), None)

    def effect_names(self) -> list[str]:
        return [e.name for e in self.effects]

    def with_effect(self, effect: EffectBase) -> Model:
        """A new model with ``effect`` added (or replacing the effect of the same name)."""
        kept = tuple(e for e in self.effects if e.name != effect.name)
        return dataclasses.replace(self, effects=(*kept, effect))

    def without_effect(self, name: str) -> Model:
        return dataclasses.replace(self, effects=tuple(e for e in self.effects if e.name != name))

    def with_law(self, law: BitRockLaw) -> Model:
        return dataclasses.replace(self, law=law)

    def top_drive_pi(self) -> tuple[float, float] | None:
        gains = [g for e in self.effects if (g := e.top_drive_pi()) is not None]
        return gains[-1] if gains else None

    def sense_downhole(
        self, t_s: np.ndarray, channels: dict[str, np.ndarray]
    ) -> dict[str, np.ndarray]:
        """Apply every sensor effect to true downhole channels (what the sub would report)."""
        for e in self.effects:
            channels = e.sensor_transform(t_s, channels)
        return channels

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "top_boundary": self.top_boundary,
            "bit_rock": {"law": self.law.name, "params": _plain(self.law.params())},
            "effects": [{"name": e.name, "params": _plain(e.params())} for e in self.effects],
        }

    def yaml_text(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False)


def _plain(params: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in params.items():
        out[k] = list(v) if isinstance(v, tuple) else v
    return out


def build_law(name: str, params: dict[str, Any], source: str = "<model>") -> BitRockLaw:
    try:
        return LAWS.get(name).from_params(params)
    except UnknownNameError as err:
        raise ConfigError(source, "bit_rock.law", name, str(err)) from err
    except (ParameterError, TypeError) as err:
        raise ConfigError(source, "bit_rock.params", params, str(err)) from err


def build_effect(
    name: str, params: dict[str, Any], source: str = "<model>", key: str = "effects"
) -> EffectBase:
    try:
        return EFFECTS.get(name).from_params(params)
    except UnknownNameError as err:
        raise ConfigError(source, f"{key}.name", name, str(err)) from err
    except (ParameterError, TypeError) as err:
        raise ConfigError(source, f"{key}.params", params, str(err)) from err


def _tuples(params: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}


def model_from_dict(d: dict[str, Any], source: str = "<model>") -> Model:
    """Build a model from an already validated description."""
    law = build_law(d["bit_rock"]["law"], _tuples(d["bit_rock"].get("params", {})), source)
    effects = []
    for i, e in enumerate(d.get("effects") or []):
        effects.append(
            build_effect(e["name"], _tuples(e.get("params", {})), source, f"effects[{i}]")
        )
    names = [e.name for e in effects]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(source, "effects", dup, "each effect may appear once")
    return Model(
        top_boundary=d.get("top_boundary", "measured_speed"),
        law=law,
        effects=tuple(effects),
        name=d.get("name", Path(source).stem),
    )


def load_model(path: str | Path) -> Model:
    return model_from_dict(load_yaml(path, "model"), str(path))


def parse_model(text: str, source: str = "<model>") -> Model:
    return model_from_dict(parse_yaml(text, "model", source), source)
