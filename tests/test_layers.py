"""The package tree follows the data flow: ``replay`` (the data plane) stands alone, ``twin``
builds on it, and no module imports another that imports it back (function-local imports
included, so a cycle cannot hide inside a function)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("replay", "twin", "schemas")


def _module_name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _imported(module: str, path: Path) -> set[str]:
    """Every module name an import statement of ``path`` names (absolute, resolved)."""
    names: set[str] = set()
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{parent}.{base}" if base else parent
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)
    return names


def _graph() -> dict[str, set[str]]:
    modules = _modules()

    def owner(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    return {
        m: {o for n in _imported(m, p) if (o := owner(n)) and o != m} for m, p in modules.items()
    }


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[v] = min(low[v], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def test_no_module_of_replay_imports_twin() -> None:
    offenders = {
        m: sorted(d for d in deps if d.split(".")[0] == "twin")
        for m, deps in _graph().items()
        if m.split(".")[0] == "replay"
    }
    assert {m: d for m, d in offenders.items() if d} == {}


def test_no_import_cycle() -> None:
    assert _cycles(_graph()) == []


def test_the_cycle_check_finds_a_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_relative_and_local_imports_are_seen(tmp_path: Path) -> None:
    pkg = tmp_path / "replay"
    pkg.mkdir()
    mod = pkg / "m.py"
    mod.write_text("def f():\n    from twin.rig import load_rig\nfrom . import codec\n")
    assert {"twin.rig", "replay.codec"} <= _imported("replay.m", mod)


def test_replay_imports_in_a_fresh_interpreter_without_twin() -> None:
    # With twin unimportable, every module of the data plane must still import.
    modules = sorted(m for m in _modules() if m.split(".")[0] == "replay")
    code = (
        "import importlib, sys\n"
        "sys.modules['twin'] = None\n"
        f"for m in {modules!r}:\n"
        "    importlib.import_module(m)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, timeout=120)


def test_the_wave_equation_generator_shares_no_physics_with_the_twin() -> None:
    # Logs made to validate the twin must not come from its own code: the generator
    # imports nothing of the twin but its error type (its corpus then imports the logs
    # through the data plane's importer, as any foreign log).
    generator = {
        m: deps
        for m, deps in _graph().items()
        if m.startswith("twin.wavesim") and m != "twin.wavesim.corpus"
    }
    assert generator
    shared = {
        m: sorted(d for d in deps if d.startswith("twin.") and not d.startswith("twin.wavesim"))
        for m, deps in generator.items()
    }
    assert {m: d for m, d in shared.items() if d and d != ["twin.errors"]} == {}
    corpus = _graph()["twin.wavesim.corpus"]
    assert not any(d.startswith(("twin.sim", "twin.physics", "twin.generator")) for d in corpus)
