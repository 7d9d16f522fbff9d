"""Effects: self-contained physical additions to a model, one module each, registered in
``EFFECTS``. Plug-ins from other distributions join through the ``twin.effects`` entry point
group (see examples/effect_plugin/README.md)."""

from __future__ import annotations

import importlib
import pkgutil

for _mod in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_mod.name}")
