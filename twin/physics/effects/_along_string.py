"""Shared geometry of effects spread along the string: node shares of a depth interval."""

from __future__ import annotations

from typing import Any

import numpy as np

from twin.physics.base import Range

# The deepest well drilled (Kola SG-3) reached 12.3 km.
DEPTH = Range(0.0, 2e4, "depth along the string, m (deepest well 12.3 km)")


def interval_lengths_m(node_depth_m: np.ndarray, top_m: float, bottom_m: float) -> np.ndarray:
    """Length of every node's tributary segment inside the interval [top_m, bottom_m].

    A node stands for the string from halfway to its upper neighbour to halfway to its
    lower one (the end nodes for the half element next to them), the same split the rig
    uses to lump element inertia onto nodes; so the lengths add up to the part of the
    interval the string spans.
    """
    depth = np.asarray(node_depth_m, dtype=float)
    mid = 0.5 * (depth[1:] + depth[:-1])
    upper = np.concatenate([depth[:1], mid])
    lower = np.concatenate([mid, depth[-1:]])
    return np.clip(np.minimum(lower, bottom_m) - np.maximum(upper, top_m), 0.0, None)


def interval_problems(obj: Any) -> list[tuple[str, object, str]]:
    """Reasons to refuse ``obj.depth_bottom_m`` against ``obj.depth_top_m`` (each one is
    within ``DEPTH``, the effect's ``RANGES``)."""
    if not obj.depth_bottom_m > obj.depth_top_m:
        return [("depth_bottom_m", obj.depth_bottom_m, f"must be > depth_top_m {obj.depth_top_m}")]
    return []
