"""``twin model add``: a model extended by one effect (parameters given or from a diagnosis)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from twin.errors import TwinError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("model", help="edit a model description")
    msub = p.add_subparsers(dest="model_command", required=True, metavar="ACTION")
    a = msub.add_parser("add", help="add (or replace) an effect and write the extended model")
    a.add_argument("model", help="model YAML")
    a.add_argument("effect", help="registered effect name (plug-ins included)")
    src = a.add_mutually_exclusive_group()
    src.add_argument("--params", default=None, metavar="k=v,...", help="effect parameters")
    src.add_argument(
        "--from",
        dest="from_json",
        default=None,
        metavar="DIR/diagnosis.json",
        help="take the fitted parameters of this effect from a diagnosis",
    )
    a.add_argument("--out", required=True, help="extended model YAML")
    a.set_defaults(func=run_add)


def params_from_diagnosis(path: str, effect: str) -> dict[str, Any]:
    p = Path(path)
    if p.is_dir():
        p = p / "diagnosis.json"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as err:
        raise TwinError(f"{p}: cannot read: {err.strerror}") from err
    except json.JSONDecodeError as err:
        raise TwinError(f"{p}: not JSON: {err}") from err
    for s in data.get("suggestions", []):
        if s.get("effect") == effect:
            return dict(s["params"])
    found = [s.get("effect") for s in data.get("suggestions", [])]
    if any(s.get("effect") == effect for s in data.get("not_above_noise", [])):
        raise TwinError(
            f"{p}: {effect} was tried but did not lower the error above the noise; "
            f"suggestions: {', '.join(found) or 'none'}"
        )
    raise TwinError(f"{p}: no suggestion {effect!r} (suggestions: {', '.join(found) or 'none'})")


def run_add(args: argparse.Namespace) -> int:
    from twin.generator import parse_effect
    from twin.physics.model import build_effect, load_model

    model = load_model(args.model)
    if args.from_json:
        params = params_from_diagnosis(args.from_json, args.effect)
    elif args.params:
        _, params = parse_effect(f"{args.effect}:{args.params}")
    else:
        params = {}
    params = {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
    effect = build_effect(args.effect, params, source=args.params or args.from_json or "defaults")
    new = model.with_effect(effect)
    Path(args.out).write_text(new.yaml_text(), encoding="utf-8")
    print(f"wrote {args.out}: {new.name} with effects {', '.join(new.effect_names())}")
    return 0
