"""Shortest Dubins paths in closed form, so that a curve's poses come batched and compiled.

OMPL's DubinsStateSpace plans and interpolates the curves, but its Python bindings expose a
path's length only (not its word and segment lengths), and interpolating one pose per call
from Python dominated the Dubins car's curve check (docs/benchmarks.md). This is the same
construction as OMPL's (Shkel & Lumelsky's six words, the shortest kept, OMPL's
DubinsStateSpace.cpp formulas), written by hand because no maintained library exposes the
segments; `DubinsSegments.matches` checks a path against OMPL's own interpolation, and callers
fall back to OMPL where it does not match (ties between words of equal length).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

EPS = 1e-6
LEFT, STRAIGHT, RIGHT = 1, 0, -1
# The six words in OMPL's order (ties go to the first, as there).
WORDS = (
    (LEFT, STRAIGHT, LEFT),  # LSL
    (RIGHT, STRAIGHT, RIGHT),  # RSR
    (RIGHT, STRAIGHT, LEFT),  # RSL
    (LEFT, STRAIGHT, RIGHT),  # LSR
    (RIGHT, LEFT, RIGHT),  # RLR
    (LEFT, RIGHT, LEFT),  # LRL
)


@numba.njit(cache=True)
def _mod2pi(x):
    return x - 2 * math.pi * math.floor(x / (2 * math.pi))


@numba.njit(cache=True)
def _words(d, alpha, beta):
    """(6, 3) each word's normalised segment lengths (t, p, q), NaN where it is infeasible
    (OMPL's dubinsLSL, ...). Compiled: the Dubins motion validator calls it per curve."""
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    out = np.full((6, 3), np.nan)
    tmp = 2 + d * d - 2 * (ca * cb + sa * sb - d * (sa - sb))
    if tmp >= -EPS:
        theta = math.atan2(cb - ca, d + sa - sb)
        out[0] = _mod2pi(theta - alpha), math.sqrt(max(tmp, 0)), _mod2pi(beta - theta)
    tmp = 2 + d * d - 2 * (ca * cb + sa * sb - d * (sb - sa))
    if tmp >= -EPS:
        theta = math.atan2(ca - cb, d - sa + sb)
        out[1] = _mod2pi(alpha - theta), math.sqrt(max(tmp, 0)), _mod2pi(theta - beta)
    tmp = d * d - 2 + 2 * (ca * cb + sa * sb - d * (sa + sb))
    if tmp >= -EPS:
        p = math.sqrt(max(tmp, 0))
        theta = math.atan2(ca + cb, d - sa - sb) - math.atan2(2, p)
        out[2] = _mod2pi(alpha - theta), p, _mod2pi(beta - theta)
    tmp = -2 + d * d + 2 * (ca * cb + sa * sb + d * (sa + sb))
    if tmp >= -EPS:
        p = math.sqrt(max(tmp, 0))
        theta = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2, p)
        out[3] = _mod2pi(theta - alpha), p, _mod2pi(theta - beta)
    tmp = 0.125 * (6 - d * d + 2 * (ca * cb + sa * sb + d * (sa - sb)))
    if abs(tmp) < 1:
        p = 2 * math.pi - math.acos(tmp)
        theta = math.atan2(ca - cb, d - sa + sb)
        t = _mod2pi(alpha - theta + 0.5 * p)
        out[4] = t, p, _mod2pi(alpha - beta - t + p)
    tmp = 0.125 * (6 - d * d + 2 * (ca * cb + sa * sb - d * (sa - sb)))
    if abs(tmp) < 1:
        p = 2 * math.pi - math.acos(tmp)
        theta = math.atan2(-ca + cb, d + sa - sb)
        t = _mod2pi(-alpha + theta + 0.5 * p)
        out[5] = t, p, _mod2pi(beta - alpha - t + p)
    return out


@dataclass(frozen=True)
class DubinsSegments:
    """The shortest Dubins path from `start` (x, y, theta) with turning radius `radius`:
    three segments of kinds `turns` (LEFT, STRAIGHT, RIGHT) and arc lengths `lengths` (m)."""

    start: np.ndarray
    radius: float
    turns: tuple[int, int, int]
    lengths: np.ndarray

    @classmethod
    def shortest(cls, start: np.ndarray, goal: np.ndarray, radius: float) -> DubinsSegments:
        start = np.asarray(start, dtype=np.float64)
        word, lengths = _shortest(start, np.asarray(goal, dtype=np.float64), radius)
        return cls(start, radius, WORDS[word], lengths)

    @property
    def length(self) -> float:
        return float(self.lengths.sum())

    def poses(self, t: np.ndarray) -> np.ndarray:
        """(n,) fractions of the length -> (n, 3) poses (x, y, theta in [-pi, pi)), as OMPL's
        interpolate gives them."""
        turns = np.asarray(self.turns, dtype=np.float64)
        t = np.ascontiguousarray(t, dtype=np.float64)
        return dubins_poses(self.start, self.radius, turns, self.lengths, t)

    __call__ = poses  # a curve t -> poses, as validators take it

    def within(self, bounds: np.ndarray, count: int) -> bool:
        """Whether `count` poses evenly spaced along the path have (x, y) inside `bounds`
        (at least (2, 2): rows x and y, columns low and high)."""
        turns = np.asarray(self.turns, dtype=np.float64)
        return dubins_within(self.start, self.radius, turns, self.lengths, count, bounds)

    def matches(self, ompl_length: float, ompl_middle: np.ndarray, tol: float = 1e-7) -> bool:
        """Whether this is OMPL's curve: the same length and the same pose half-way."""
        middle = self.poses(np.array([0.5]))[0]
        turn = abs((middle[2] - ompl_middle[2] + math.pi) % (2 * math.pi) - math.pi)
        scale = tol * max(1.0, ompl_length)
        return (
            abs(self.length - ompl_length) <= scale
            and math.hypot(middle[0] - ompl_middle[0], middle[1] - ompl_middle[1]) <= scale
            and turn <= tol
        )


@numba.njit(cache=True)
def _shortest(start, goal, radius):
    """The shortest word's index in WORDS and its (3,) segment lengths (m)."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    d = math.hypot(dx, dy) / radius
    th = math.atan2(dy, dx)
    alpha, beta = _mod2pi(start[2] - th), _mod2pi(goal[2] - th)
    if d < EPS and abs(alpha - beta) < EPS:
        return 0, np.array([0.0, d * radius, 0.0])
    words = _words(d, alpha, beta)
    word, best = 0, np.inf
    for w in range(6):
        total = words[w, 0] + words[w, 1] + words[w, 2]
        if total < best:  # NaN (infeasible) never is
            word, best = w, total
    return word, words[word] * radius


@numba.njit(cache=True)
def dubins_poses(start, radius, turns, lengths, t):
    """(n,) fractions t of the path start -> (segments turns (3,), lengths (3,)) -> (n, 3)
    poses. Compiled: the certified validator's compiled walk calls it (compiled_walk.py)."""
    total = lengths[0] + lengths[1] + lengths[2]
    out = np.empty((len(t), 3))
    for i in range(len(t)):
        s = min(max(t[i], 0.0), 1.0) * total
        x, y, theta = start[0], start[1], start[2]
        for segment in range(3):
            turn, length = turns[segment], lengths[segment]
            v = min(max(s, 0.0), length)
            s -= v
            if turn == STRAIGHT:
                x, y = x + v * math.cos(theta), y + v * math.sin(theta)
            else:  # an arc of radius r about the centre on the turn's side
                turned = theta + turn * v / radius
                x += turn * radius * (math.sin(turned) - math.sin(theta))
                y -= turn * radius * (math.cos(turned) - math.cos(theta))
                theta = turned
        out[i, 0], out[i, 1] = x, y
        out[i, 2] = np.mod(theta + np.pi, 2 * np.pi) - np.pi
    return out


@numba.njit(cache=True)
def dubins_within(start, radius, turns, lengths, count, bounds):
    """DubinsSegments.within, compiled (the Dubins motion validator calls it per curve)."""
    xy = dubins_poses(start, radius, turns, lengths, np.linspace(0.0, 1.0, count))[:, :2]
    for i in range(count):
        for j in range(2):
            if not bounds[j, 0] <= xy[i, j] <= bounds[j, 1]:
                return False
    return True


def ompl_curve(space, a, b, radius: float) -> tuple[Callable[[np.ndarray], np.ndarray], float]:
    """The curve t -> (n, 3) poses of OMPL's DubinsStateSpace `space` from state a to state b,
    and its length: closed form where it is OMPL's curve (always but for ties between words),
    else one OMPL interpolate call per pose."""
    scratch = space.allocState()

    def interpolated(t: np.ndarray) -> np.ndarray:
        out = np.empty((len(t), 3))
        for i, ti in enumerate(t):
            space.interpolate(a, b, float(ti), scratch)
            out[i] = scratch.getX(), scratch.getY(), scratch.getYaw()
        return out

    def pose(state) -> np.ndarray:
        return np.array([state.getX(), state.getY(), state.getYaw()])

    length = space.distance(a, b)
    segments = DubinsSegments.shortest(pose(a), pose(b), radius)
    matches = segments.matches(length, interpolated(np.array([0.5]))[0])
    return (segments if matches else interpolated), length
