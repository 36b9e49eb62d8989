"""Polylines: the planned paths as (K, D) arrays of waypoints."""

from __future__ import annotations

import math

import numpy as np


def path_length(states: np.ndarray) -> float:
    """Length of a (K, D) polyline (0 for fewer than two states)."""
    if len(states) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(states, axis=0), axis=1).sum())


def densify(states: np.ndarray, spacing: float) -> np.ndarray:
    """(K, D) polyline -> (M, D) points no more than `spacing` apart, vertices included."""
    pieces = [states[:1]]
    for a, b in zip(states[:-1], states[1:], strict=True):
        count = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing))
        pieces.append(a + np.arange(1, count + 1)[:, None] / count * (b - a))
    return np.concatenate(pieces)
