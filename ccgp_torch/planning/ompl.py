"""OMPL glue: the state space (R^n, or Dubins for the car), the CCGP motion validator, planners
by name, path extraction.

Besides robots/dubins.dubins_curve (which samples a Dubins curve), this is the only module that
imports OMPL. Every OMPL object lives inside `plan_path` and is released before it returns (only
numpy arrays leave it), so nanobind finds nothing leaked at interpreter exit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from ccgp_torch.config import GOAL_THRESHOLD
from ccgp_torch.errors import PlanningError
from ccgp_torch.parallel import intra_op_threads
from ccgp_torch.planning.validators import Validator
from ccgp_torch.polylines import path_length
from ccgp_torch.robots.dubins_path import DubinsSegments, ompl_curve
from ccgp_torch.seeds import ompl_seed


@dataclass(frozen=True)
class PlanResult:
    """What a planner produced, as plain arrays.

    Attributes:
        states: (K, D) waypoints of the path OMPL returned: a solution, or its approximate
            solution (the tree's path closest to the goal); empty when it returned none.
        solved: the path reaches the goal region (OMPL's exact solution).
        approximate: the path is an approximate solution: it ends outside the goal region.
        planning_time_s: wall time of `solve`.
        tree_vertices: (V, D) planner data vertices; tree_edges: (E, 2) vertex index pairs.
        motion_checks: checkMotion calls made by OMPL.
        length: of the path in the plane (Dubins curves: their arc length), metres.
    """

    states: np.ndarray
    solved: bool
    approximate: bool
    planning_time_s: float
    tree_vertices: np.ndarray
    tree_edges: np.ndarray
    motion_checks: int
    length: float


def geometric_planners() -> list[str]:
    """Names of the OMPL geometric planners these bindings expose."""
    return sorted(
        name
        for name in dir(og)
        if isinstance(getattr(og, name), type) and issubclass(getattr(og, name), ob.Planner)
    )


# Planners that evaluate the termination condition on a second thread. A condition written in
# Python would wait there forever for the GIL, which the planning thread holds throughout
# `solve`, so these get OMPL's own timed condition: no progress bar, no edge budget.
THREADED_TERMINATION = {"PRM", "PRMstar"}
BOUNDS_SPACING = 0.02  # metres between the points of a Dubins curve checked against the bounds


class StateIO:
    """Reads and writes OMPL states as (D,) arrays: R^n, or (x, y, theta) of a Dubins space."""

    def __init__(self, dim: int, turning_radius: float | None = None) -> None:
        self.dim, self.turning_radius = dim, turning_radius
        self.dubins = turning_radius is not None

    def get(self, state: ob.State) -> np.ndarray:
        if self.dubins:
            return np.array([state.getX(), state.getY(), state.getYaw()])
        return np.array([state[i] for i in range(self.dim)])

    def put(self, state: ob.State, values: np.ndarray) -> None:
        if self.dubins:
            state.setX(float(values[0]))
            state.setY(float(values[1]))
            state.setYaw(float(values[2]))
        else:
            for i, v in enumerate(values):
                state[i] = float(v)


class CCGPMotionValidator(ob.MotionValidator):
    """OMPL motion validator that asks a Validator about the whole edge: straight in R^n, the
    Dubins curve (the space's own interpolation) in a Dubins space."""

    def __init__(
        self, si: ob.SpaceInformation, validator: Validator, io: StateIO, bounds: np.ndarray
    ) -> None:
        super().__init__(si)
        self.validator = validator
        self.bounds = bounds
        self.io = io
        self.space = si.getStateSpace()
        self.calls = 0

    def checkMotion(self, s1: ob.State, s2: ob.State) -> bool:  # noqa: N802 (OMPL's name)
        self.calls += 1
        radius = self.io.turning_radius
        if radius is None:  # straight edges in R^n
            return self.validator.check_edge(self.io.get(s1), self.io.get(s2))
        curve, length = ompl_curve(self.space, s1, s2, radius)
        # OMPL checks the bounds at states only; a Dubins curve can leave them in between.
        count = max(2, math.ceil(length / BOUNDS_SPACING) + 1)
        if isinstance(curve, DubinsSegments):
            if not curve.within(self.bounds, count):
                return False
        else:
            xy = curve(np.linspace(0.0, 1.0, count))[:, :2]
            if np.any(xy < self.bounds[:, 0]) or np.any(xy > self.bounds[:, 1]):
                return False
        return self.validator.check_curve(curve, length, turn_rate=1.0 / radius)


def _state_checker(validator: Validator, io: StateIO):
    def is_valid(state: ob.State) -> bool:
        return validator.check_state(io.get(state))

    return is_valid


def _seed_ompl(seed: int) -> None:
    """Reseed OMPL's process-wide seed generator for one plan (see ccgp_torch.seeds), quietly.

    OMPL gives each sampler a seed from one generator when the sampler is made. Every OMPL
    object of a plan is made after this call, so a plan depends on its own seed alone, whatever
    ran before it in the process (tests/test_planning.py checks it). OMPL logs an error when
    it is reseeded after sampling started, as it assumes one seed per process; that message is
    silenced because the reseed is deliberate, and OMPL's console stays silent for the plan: its
    "Error: ..." and "Warning: ..." lines would stand beside ours, which say every outcome a
    user acts on (no solution, an approximate path, a start or goal refused).
    """
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(ompl_seed(seed))


def _planner_data(si: ob.SpaceInformation, planner: ob.Planner, io: StateIO):
    data = ob.PlannerData(si)
    planner.getPlannerData(data)
    count = data.numVertices()
    vertices = np.array([io.get(data.getVertex(i).getState()) for i in range(count)])
    edges = np.array([(i, j) for i in range(count) for j in data.getEdges(i)], dtype=np.int64)
    return vertices.reshape(-1, io.dim), edges.reshape(-1, 2)


def _budget(
    seconds: float, max_edges: int | None, motions: CCGPMotionValidator | None, bar: Any | None
) -> ob.PlannerTerminationCondition:
    """Stop after `seconds`, or once `max_edges` edges were checked; with a tqdm `bar`, show
    the time budget spent (in tenths of a second)."""
    if bar is None and max_edges is None:  # OMPL's own, callable from any thread
        return ob.timedPlannerTerminationCondition(seconds)
    deadline = time.perf_counter() + seconds

    def done() -> bool:
        left = deadline - time.perf_counter()
        if bar is not None:
            spent = round(min(seconds, seconds - left), 1)
            if spent > bar.n:
                bar.update(spent - bar.n)
        counted = motions.calls if motions is not None else 0
        return left <= 0 or (max_edges is not None and counted >= max_edges)

    return ob.PlannerTerminationCondition(done)


def _check_problem(
    validator: Validator,
    bounds: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    planner: str,
    max_edges: int | None,
    bounds_name: str,
) -> None:
    """Refuse an unknown planner, a start or goal out of bounds or failing the constraint, and
    an edge budget for a planner that cannot keep one (PlanningError naming the field)."""
    if planner not in geometric_planners():
        reason = (
            f"unknown OMPL planner {planner!r}; choose one of {', '.join(geometric_planners())}"
        )
        raise PlanningError(f"field 'planner': {reason}", "planner", reason)
    for name, q in (("start", start), ("goal", goal)):
        inside = q[: len(bounds)]  # a car's heading is not bounded
        if np.any(inside < bounds[:, 0]) or np.any(inside > bounds[:, 1]):
            reason = f"{q.tolist()} lies outside {bounds_name} {bounds.tolist()}"
            raise PlanningError(f"field '{name}': {reason}", name, reason)
        if not validator.check_state(q):
            seen = validator.describe(q)
            reason = f"{q.tolist()} fails {validator.constraint}" + (f": {seen}" if seen else "")
            raise PlanningError(f"field '{name}': {reason}", name, reason)
    if planner in THREADED_TERMINATION and max_edges is not None:
        raise PlanningError(
            f"field 'edges': {planner} checks its budget on a second thread, where only a time "
            "budget works; remove 'edges' or pick another planner"
        )


def _time_bar(planner: str, time_limit: float) -> Any:
    """A progress bar of the spent time budget (shown on a terminal only)."""
    from tqdm.auto import tqdm

    return tqdm(
        total=round(time_limit, 1), desc=f"{planner} time budget", unit="s", leave=False,
        disable=None,
    )  # fmt: skip


def plan_path(
    validator: Validator,
    bounds: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    *,
    planner: str = "RRT",
    time_limit: float = 5.0,
    goal_threshold: float = GOAL_THRESHOLD,
    step_range: float | None = None,
    max_edges: int | None = None,
    seed: int = 0,
    threads: int | None = 1,
    progress: bool = False,
    turning_radius: float | None = None,
    bounds_name: str = "the bounds",
) -> PlanResult:
    """Plan from start to goal in the box `bounds` with CCGP state and edge validity.

    Args:
        validator: decides states and edges (its counters accumulate).
        bounds: (D, 2) [low, high] per dimension.
        start, goal: (D,) states; both must be in bounds and satisfy the chance constraint.
        planner: OMPL geometric planner by name (see `geometric_planners`).
        time_limit: seconds; goal_threshold: goal region radius; step_range: planner range.
        max_edges: also stop after this many edge checks (a budget that, unlike time, gives
            the same plan on every machine).
        seed: seeds OMPL's samplers for this plan (see _seed_ompl).
        threads: torch and BLAS threads while planning (parallel.intra_op_threads).
        progress: show the spent time budget as a progress bar (on a terminal).
        turning_radius: plan in OMPL's DubinsStateSpace with this minimum turning radius:
            states are (x, y, theta), `bounds` bound (x, y), edges are Dubins curves.
        bounds_name: what the bounds are, in words, for error messages.
    Raises:
        PlanningError: for an unknown planner, or a start or goal that is invalid.
    """
    dubins = turning_radius is not None
    io = StateIO(3 if dubins else len(bounds), turning_radius)
    _check_problem(validator, bounds, start, goal, planner, max_edges, bounds_name)
    threaded = planner in THREADED_TERMINATION
    _seed_ompl(seed)
    space = ob.DubinsStateSpace(turning_radius) if dubins else ob.RealVectorStateSpace(len(bounds))
    ompl_bounds = ob.RealVectorBounds(len(bounds))
    for i, (lo, hi) in enumerate(bounds):
        ompl_bounds.setLow(i, float(lo))
        ompl_bounds.setHigh(i, float(hi))
    space.setBounds(ompl_bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(_state_checker(validator, io))
    motion_validator = CCGPMotionValidator(si, validator, io, np.asarray(bounds))
    si.setMotionValidator(motion_validator)
    si.setup()
    s, g = space.allocState(), space.allocState()
    io.put(s, start)
    io.put(g, goal)
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(s, g, goal_threshold)
    algo = getattr(og, planner)(si)
    if step_range is not None and hasattr(algo, "setRange"):
        algo.setRange(step_range)
    algo.setProblemDefinition(pdef)
    algo.setup()
    bar = _time_bar(planner, time_limit) if progress and not threaded else None
    with intra_op_threads(threads):
        t0 = time.perf_counter()
        algo.solve(_budget(float(time_limit), max_edges, motion_validator, bar))
        elapsed = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    solved = pdef.hasExactSolution()
    states, length = np.zeros((0, io.dim)), 0.0
    if pdef.hasSolution():
        path = pdef.getSolutionPath()
        states = np.array([io.get(path.getState(i)) for i in range(path.getStateCount())])
        length = float(path.length()) if dubins else path_length(states)
    vertices, edges = _planner_data(si, algo, io)
    calls = motion_validator.calls
    approximate = len(states) > 0 and not solved
    return PlanResult(states, solved, approximate, elapsed, vertices, edges, calls, length)
