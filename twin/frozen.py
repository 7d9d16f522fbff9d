"""Copies of frozen dataclass instances, for the pure steps that make several a sample."""

from __future__ import annotations

from typing import Any, TypeVar

T = TypeVar("T")


def evolve(obj: T, **changes: Any) -> T:
    """A copy of a frozen dataclass instance with ``changes``: ``dataclasses.replace``
    without its per-call field introspection (the steps run once per sample or grid step),
    and without ``__post_init__`` (states carry no checks)."""
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    new.__dict__.update(changes)
    return new
