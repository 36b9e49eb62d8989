"""OMPL glue: the state space, the CCGP motion validator, planners by name, path extraction.

This is the only module that imports OMPL. Every OMPL object lives inside `plan_path` and is
released before it returns (only numpy arrays leave it), so nanobind finds nothing leaked at
interpreter exit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from ccgp_torch.errors import PlanningError
from ccgp_torch.paths import path_length
from ccgp_torch.validators import Validator


@dataclass(frozen=True)
class PlanResult:
    """What a planner produced, as plain arrays.

    Attributes:
        states: (K, D) waypoints of the solution path (empty when none was found).
        solved: a path was returned (exact or approximate); exact: it reaches the goal region.
        planning_time_s: wall time of `solve`.
        tree_vertices: (V, D) planner data vertices; tree_edges: (E, 2) vertex index pairs.
        motion_checks: checkMotion calls made by OMPL.
    """

    states: np.ndarray
    solved: bool
    exact: bool
    planning_time_s: float
    tree_vertices: np.ndarray
    tree_edges: np.ndarray
    motion_checks: int

    @property
    def length(self) -> float:
        return path_length(self.states)


def geometric_planners() -> list[str]:
    """Names of the OMPL geometric planners these bindings expose."""
    return sorted(
        name
        for name in dir(og)
        if isinstance(getattr(og, name), type) and issubclass(getattr(og, name), ob.Planner)
    )


class CCGPMotionValidator(ob.MotionValidator):
    """OMPL motion validator that asks a Validator about the whole straight edge."""

    def __init__(self, si: ob.SpaceInformation, validator: Validator, dim: int) -> None:
        super().__init__(si)
        self.validator = validator
        self.dim = dim
        self.calls = 0

    def checkMotion(self, s1: ob.State, s2: ob.State) -> bool:  # noqa: N802 (OMPL's name)
        self.calls += 1
        return self.validator.check_edge(_values(s1, self.dim), _values(s2, self.dim))


def _values(state: ob.State, dim: int) -> np.ndarray:
    return np.array([state[i] for i in range(dim)])


def _state_checker(validator: Validator, dim: int):
    def is_valid(state: ob.State) -> bool:
        return validator.check_state(_values(state, dim))

    return is_valid


_ompl_seeded = False  # mirrors OMPL's own process-wide "sampling started" state


def _seed_ompl(seed: int) -> None:
    """Seed OMPL's process-wide seed generator, once per process.

    OMPL derives every sampler's seed from one generator and refuses (with an error message) to
    reseed it after sampling started; later plans in the same process are still deterministic
    given the order in which they run. OMPL also refuses seed 0, hence the derived seed.
    """
    global _ompl_seeded
    if not _ompl_seeded:
        ou.RNG.setSeed(int(np.random.SeedSequence(seed).generate_state(1)[0]) or 1)
        _ompl_seeded = True


def _set_state(state: ob.State, values: np.ndarray) -> None:
    for i, v in enumerate(values):
        state[i] = float(v)


def _planner_data(si: ob.SpaceInformation, planner: ob.Planner, dim: int):
    data = ob.PlannerData(si)
    planner.getPlannerData(data)
    count = data.numVertices()
    vertices = np.array([_values(data.getVertex(i).getState(), dim) for i in range(count)])
    edges = np.array([(i, j) for i in range(count) for j in data.getEdges(i)], dtype=np.int64)
    return vertices.reshape(-1, dim), edges.reshape(-1, 2)


def _time_budget(seconds: float, bar: Any | None) -> ob.PlannerTerminationCondition:
    """Stop after `seconds`; with a tqdm `bar`, show the budget spent (in tenths of a second)."""
    if bar is None:
        return ob.timedPlannerTerminationCondition(seconds)
    deadline = time.perf_counter() + seconds

    def done() -> bool:
        left = deadline - time.perf_counter()
        spent = round(min(seconds, seconds - left), 1)
        if spent > bar.n:
            bar.update(spent - bar.n)
        return left <= 0

    return ob.PlannerTerminationCondition(done)


def plan_path(
    validator: Validator,
    bounds: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    *,
    planner: str = "RRT",
    time_limit: float = 5.0,
    goal_threshold: float = 0.05,
    step_range: float | None = None,
    seed: int = 0,
    progress: bool = False,
) -> PlanResult:
    """Plan from start to goal in the box `bounds` with CCGP state and edge validity.

    Args:
        validator: decides states and edges (its counters accumulate).
        bounds: (D, 2) [low, high] per dimension.
        start, goal: (D,) states; both must be in bounds and satisfy the chance constraint.
        planner: OMPL geometric planner by name (see `geometric_planners`).
        time_limit: seconds; goal_threshold: goal region radius; step_range: planner range.
        seed: seeds OMPL's sampler (the first call in a process seeds it; see _seed_ompl).
        progress: show the spent time budget as a progress bar (on a terminal).
    Raises:
        PlanningError: for an unknown planner, or a start or goal that is invalid.
    """
    dim = len(bounds)
    if planner not in geometric_planners():
        raise PlanningError(
            f"field 'planner': unknown OMPL planner {planner!r}; "
            f"choose one of {', '.join(geometric_planners())}"
        )
    for name, q in (("start", start), ("goal", goal)):
        if np.any(q < bounds[:, 0]) or np.any(q > bounds[:, 1]):
            raise PlanningError(
                f"field '{name}': {q.tolist()} lies outside the world bounds {bounds.tolist()}"
            )
        if not validator.check_state(q):
            raise PlanningError(f"field '{name}': {q.tolist()} fails {validator.constraint}")

    ou.setLogLevel(ou.LOG_WARN)
    _seed_ompl(seed)
    space = ob.RealVectorStateSpace(dim)
    ompl_bounds = ob.RealVectorBounds(dim)
    for i, (lo, hi) in enumerate(bounds):
        ompl_bounds.setLow(i, float(lo))
        ompl_bounds.setHigh(i, float(hi))
    space.setBounds(ompl_bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(_state_checker(validator, dim))
    motion_validator = CCGPMotionValidator(si, validator, dim)
    si.setMotionValidator(motion_validator)
    si.setup()
    s, g = space.allocState(), space.allocState()
    _set_state(s, start)
    _set_state(g, goal)
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(s, g, goal_threshold)
    algo = getattr(og, planner)(si)
    if step_range is not None and hasattr(algo, "setRange"):
        algo.setRange(step_range)
    algo.setProblemDefinition(pdef)
    algo.setup()
    t0 = time.perf_counter()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(
            total=round(time_limit, 1),
            desc=f"{planner} time budget",
            unit="s",
            leave=False,
            disable=None,
        )
    algo.solve(_time_budget(float(time_limit), bar))
    elapsed = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    solved, exact = pdef.hasSolution(), pdef.hasExactSolution()
    states = np.zeros((0, dim))
    if solved:
        path = pdef.getSolutionPath()
        states = np.array([_values(path.getState(i), dim) for i in range(path.getStateCount())])
    vertices, edges = _planner_data(si, algo, dim)
    return PlanResult(states, solved, exact, elapsed, vertices, edges, motion_validator.calls)
