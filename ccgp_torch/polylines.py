"""Polylines: the planned paths as (K, D) arrays of waypoints."""

from __future__ import annotations

import math

import numpy as np
import torch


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


def anchor_ends(
    ends: torch.Tensor, focus: torch.Tensor | None, fraction: float, generator: torch.Generator
) -> torch.Tensor:
    """Random paths' (count, 2, D) start and end states with, for each path with probability
    `fraction`, one of them (start or end, at random) replaced by a state drawn uniformly from
    `focus` (F, D): collection's `focus`. Without focus states the ends are returned as they
    are and no random numbers are drawn (earlier datasets stay as they were)."""
    if focus is None or len(focus) == 0 or fraction == 0:
        return ends
    count = len(ends)
    u = torch.rand(count, 2, generator=generator, dtype=torch.float64)
    pick = torch.randint(len(focus), (count,), generator=generator)
    anchored = torch.nonzero(u[:, 0] < fraction)[:, 0]
    which = (u[anchored, 1] < 0.5).long()  # 0: the path starts at the focus state, 1: ends
    ends = ends.clone()
    ends[anchored, which] = focus.to(ends)[pick[anchored]]
    return ends


def random_lines(
    bounds: np.ndarray,
    count: int,
    margin: float,
    spacing: float,
    generator: torch.Generator,
    focus: torch.Tensor | None = None,
    focus_fraction: float = 0.0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Straight-line waypoint paths with endpoints uniform over the (D, 2) bounds grown by
    `margin`, waypoints `spacing` apart; a share `focus_fraction` of them start or end at one
    of the `focus` states (anchor_ends).

    Returns:
        waypoints (count, W, D) padded with each line's goal, and lengths (count,).
    """
    b = torch.as_tensor(bounds, dtype=torch.float64)
    lo, hi = b[:, 0] - margin, b[:, 1] + margin
    ends = lo + (hi - lo) * torch.rand(count, 2, len(b), generator=generator, dtype=torch.float64)
    ends = anchor_ends(ends, focus, focus_fraction, generator)
    start, goal = ends[:, 0], ends[:, 1]
    lengths = ((goal - start).norm(dim=-1) / spacing).ceil().long().clamp_min(1) + 1
    width = int(lengths.max())
    frac = torch.arange(width, dtype=torch.float64) / (lengths[:, None] - 1)  # (count, W)
    waypoints = start[:, None] + frac.clamp_max(1.0)[..., None] * (goal - start)[:, None]
    return waypoints, lengths
