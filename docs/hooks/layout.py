"""mkdocs hook: the package-layout page, one line per package, module and schema, read from
their docstrings (and the schemas' titles) at every build, so the page follows the code."""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("replay", "twin", "schemas")
MARKER = "<!-- layout: generated -->"
# first sentence: up to a full stop followed by a space or the end of the paragraph
SENTENCE = re.compile(r"^(.+?\.)(?:\s|$)")


def first_sentence(doc: str | None) -> str:
    """The first sentence of a docstring's first paragraph, on one line."""
    paragraph = " ".join((doc or "").split("\n\n")[0].split())
    m = SENTENCE.match(paragraph)
    return m.group(1) if m else paragraph


def module_rows(package: str) -> list[tuple[str, str]]:
    """``(path, first sentence)`` of every module of ``package``, a package before its
    modules; ``__main__`` modules hold no more than the entry point and are left out."""
    rows = []
    for path in sorted((ROOT / package).rglob("*.py"), key=lambda p: (*p.parent.parts, p.stem)):
        if path.stem == "__main__" or "__pycache__" in path.parts:
            continue
        rel = path.relative_to(ROOT)
        name = f"{rel.parent}/" if path.stem == "__init__" else str(rel)
        rows.append((name, first_sentence(ast.get_docstring(ast.parse(path.read_text())))))
    return rows


def schema_rows() -> list[tuple[str, str]]:
    rows = []
    for path in sorted((ROOT / "schemas").glob("*.json")):
        schema = json.loads(path.read_text())
        rows.append((str(path.relative_to(ROOT)), first_sentence(schema.get("description"))))
    return rows


def escape_cell(text: str) -> str:
    return text.replace("|", "\\|")


def layout_markdown() -> str:
    """One table per top-level package: module and what its docstring says it holds."""
    parts = []
    for package in PACKAGES:
        rows = module_rows(package) + (schema_rows() if package == "schemas" else [])
        parts.append(f"## `{package}/`\n\n| module | holds |\n| --- | --- |")
        parts.extend(f"| `{name}` | {escape_cell(text)} |" for name, text in rows)
        parts.append("")
    return "\n".join(parts)


def on_page_markdown(markdown: str, page: Any, **_: Any) -> str:
    if page.file.src_uri != "layout.md":
        return markdown
    return markdown.replace(MARKER, layout_markdown())
