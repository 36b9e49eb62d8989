"""Planning to a path budget: iterative risk allocation, then verification by execution.

`plan_to_risk` turns the path's collision budget `risk` (Δ) into a per-state δ by iterative
risk allocation (Ono & Williams): plan at δ, bound the path's risk B with the model
(plan_execute.plan_bound, Boole over the tracker's steps), rescale δ by Δ / B and replan (over
the budget, the δ rescaled is the one the path uses: its worst waypoint's probability), until
tightness·Δ <= B <= Δ or `risk_rounds` are spent; it returns the shortest path whose bound is
within the budget (a bound far below Δ would mean a needlessly long path). A round that finds
no path doubles δ. With `verify`, the chosen path is executed up to `verify.trials` times in the
true world (four batches that stop once the verdict is clear, Bonferroni-corrected); with
`verify.required`, a path whose Clopper-Pearson upper bound exceeds Δ is not returned: the
target the bound must meet shrinks by Δ / upper and the allocation reruns, at most
`verify.rounds` times (this catches model error the bound cannot see).

It calls the planner and the executor (plan_execute); neither calls it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ccgp_torch.config import PlanConfig
from ccgp_torch.errors import NoSolutionError, PlanningError, VerificationError
from ccgp_torch.execution import execute_path
from ccgp_torch.gp import GPPredictor
from ccgp_torch.plan_execute import PlanOutcome, finish, plan_bound, plan_once
from ccgp_torch.planning import PlanResult
from ccgp_torch.risk import PathRiskBound, clopper_pearson_upper
from ccgp_torch.robots import Robot
from ccgp_torch.seeds import verification_seed
from ccgp_torch.validators import Validator
from ccgp_torch.worlds import Scene, World

MAX_DELTA = 0.49  # a per-state delta below 1/2 (c(delta) > 0)
VERIFY_LOOKS = 4  # batches of a verification, each a chance to stop early


@dataclass(frozen=True)
class AllocationRound:
    """One planning round: its per-state delta, whether it found a path, the path's length and
    the model's bound on its risk (None when unsolved), and its planning time."""

    delta: float
    solved: bool
    length: float | None
    risk_bound: float | None
    planning_time_s: float


@dataclass(frozen=True)
class Verification:
    """One verification of a path: `failures` of `trials` executions, the upper bound at
    `confidence`, and whether it is within the budget."""

    delta: float
    trials: int
    failures: int
    risk_mc: float
    risk_mc_upper: float
    confidence: float
    passed: bool


@dataclass(frozen=True)
class _Candidate:
    delta: float
    result: PlanResult
    validator: Validator
    bound: PathRiskBound


def plan_to_risk(
    config: PlanConfig,
    predictor: GPPredictor,
    world: World | Scene,
    robot: Robot,
    progress: bool = False,
) -> PlanOutcome:
    """Plan to the path budget config.risk (module docstring); the outcome's `config.delta` is
    the allocated delta, its planning time that of every round and verification together.

    A failure (no path within the budget; no path that passed a required verification) is
    returned as the outcome's `failure` with result.solved False, so that callers still write
    what was tried.
    """
    budget, verify = config.risk, config.verify
    assert budget is not None
    t0 = time.perf_counter()
    target, delta = budget, budget / 2
    rounds: list[AllocationRound] = []
    checks: list[Verification] = []
    chosen = last = None
    for v in range(verify.rounds if verify is not None and verify.required else 1):
        chosen, last, delta = _allocate(
            config, predictor, world, robot, target, delta, rounds, progress
        )
        if chosen is None or verify is None:
            break
        check = _verify(config, world, robot, chosen, v)
        checks.append(check)
        if check.passed or not verify.required:
            break
        # The model was optimistic by at least this factor on this path: ask more of its bound.
        target *= budget / check.risk_mc_upper
        delta = chosen.delta * budget / check.risk_mc_upper
    failure = None
    if chosen is None:
        failure = NoSolutionError(
            f"field 'risk': no path with a risk bound within {target:g} after {len(rounds)} "
            f"rounds of {config.planner} ({config.budget} each; per-state deltas "
            f"{', '.join(f'{r.delta:.3g}' for r in rounds)}); raise risk, risk_rounds or time"
        )
    elif verify is not None and verify.required and not checks[-1].passed:
        failure = VerificationError(
            f"field 'verify': no path passed verification within {verify.rounds} rounds (last: "
            f"{checks[-1].failures} of {checks[-1].trials} executions failed, upper bound "
            f"{checks[-1].risk_mc_upper:.4f} > risk {budget:g}); raise risk or verify.rounds"
        )
    bound = None
    if failure is None:
        result, validator, delta, bound = (
            chosen.result,
            chosen.validator,
            chosen.delta,
            chosen.bound,
        )
    else:  # the last round's tree (and path, if any) for the pictures, marked unsolved
        result, validator, delta = last
        result = replace(result, solved=False)
    result = replace(result, planning_time_s=time.perf_counter() - t0)
    return finish(
        config.model_copy(update={"delta": delta}),
        predictor,
        world,
        robot,
        result,
        validator,
        bound,
        allocation=tuple(rounds),
        verification=tuple(checks),
        failure=failure,
    )


def _allocate(
    config: PlanConfig,
    predictor: GPPredictor,
    world: World | Scene,
    robot: Robot,
    target: float,
    delta: float,
    rounds: list[AllocationRound],
    progress: bool,
) -> tuple[_Candidate | None, tuple[PlanResult, Validator, float], float]:
    """Iterative risk allocation to `target`, from `delta`, appending to `rounds`: the shortest
    path whose bound is <= target (None if none), the last round's plan, and the delta a
    further round would start from.

    Raises:
        PlanningError: no round could plan at all (e.g. the start fails every delta tried).
    """
    lowest = predictor.min_delta * (1 + 1e-9)
    best, last, error = None, None, None
    low, high = 0.0, 1.0  # deltas known too low (no path, or a needlessly safe one) / too high
    previous = None  # the last round's path
    for _ in range(config.risk_rounds):
        delta = float(np.clip(delta, lowest, MAX_DELTA))
        try:
            result, validator = plan_once(
                config.model_copy(update={"delta": delta}), predictor, world, robot, progress
            )
        except PlanningError as exc:  # e.g. a start that fails this delta's constraint
            error, result = exc, None
        if result is None or not result.solved:
            time_s = 0.0 if result is None else result.planning_time_s
            rounds.append(AllocationRound(delta, False, None, None, time_s))
            last = last if result is None else (result, validator, delta)
            low = max(low, delta)
            delta = _between(2 * delta, low, high)
            continue
        last = (result, validator, delta)
        path_bound = plan_bound(config, predictor, robot, result.states)
        bound = path_bound.bound
        rounds.append(AllocationRound(delta, True, result.length, bound, result.planning_time_s))
        if bound <= target and (best is None or result.length < best.result.length):
            best = _Candidate(delta, result, validator, path_bound)
        if config.risk_tightness * target <= bound <= target:
            break
        if bound == 0.0 or (bound > target and delta <= lowest):
            break  # nothing to rescale by, or no lower delta to try
        if bound < target and previous is not None and np.array_equal(previous, result.states):
            break  # a higher delta gave the same path: the planner has no riskier one to give
        previous = result.states
        if bound > target:
            high = min(high, delta)
            # Rescale the delta the path uses (its worst waypoint's probability): a delta
            # above it would accept the same path again.
            delta = _between(min(delta, float(path_bound.p.max())) * target / bound, low, high)
        else:
            low = max(low, delta)
            delta = _between(delta * target / bound, low, high)
    if last is None:
        raise error
    return best, last, delta


def _between(delta: float, low: float, high: float) -> float:
    """`delta` if it lies strictly between the deltas known too low and too high, else their
    geometric mean (bisection in log delta once both ends are known)."""
    if low < delta < high or low == 0.0 or high == 1.0:
        return delta
    return float(np.sqrt(low * high))


def _verify(
    config: PlanConfig, world: World | Scene, robot: Robot, chosen: _Candidate, round_: int
) -> Verification:
    """Execute the chosen path up to verify.trials times (their own seeds) against the budget,
    in VERIFY_LOOKS equal batches: stop at the first look whose upper bound is within the
    budget, or once no later look could bring it there. Each look's bound is at confidence
    1 - (1 - confidence) / VERIFY_LOOKS (Bonferroni), so the verdict keeps `confidence` however
    early it comes."""
    verify = config.verify
    confidence = 1 - (1 - verify.confidence) / VERIFY_LOOKS
    batch = math.ceil(verify.trials / VERIFY_LOOKS)
    failures = trials = 0
    for look in range(VERIFY_LOOKS):
        count = min(batch, verify.trials - trials)
        if count <= 0:
            break
        executions = execute_path(
            robot,
            world,
            chosen.result.states,
            count,
            seed=verification_seed(config.seed, round_, look),
            waypoint_spacing=config.waypoint_spacing,
        )
        failures += count - int(executions.success.sum())
        trials += count
        upper = clopper_pearson_upper(failures, trials, confidence)
        best_case = clopper_pearson_upper(failures, verify.trials, confidence)
        if upper <= config.risk or best_case > config.risk:
            break
    return Verification(
        chosen.delta,
        trials,
        failures,
        failures / trials,
        upper,
        verify.confidence,
        upper <= config.risk,
    )
