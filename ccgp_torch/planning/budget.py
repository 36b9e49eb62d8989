"""Planning to a path budget: iterative risk allocation, then verification by execution.

`plan_to_risk` turns the path's collision budget Δ into a per-state δ by iterative risk
allocation (Ono & Williams): plan at δ, bound the path's risk B with the model (Boole over the
tracker's steps, planning.risk), rescale δ by Δ / B and replan (over the budget, the δ rescaled
is the one the path uses: its worst waypoint's probability), until tightness·Δ <= B <= Δ or the
rounds are spent; it returns the shortest path whose bound is within the budget (a bound far
below Δ would mean a needlessly long path). A round that finds no path doubles δ. With
`verify`, the chosen path is executed up to `verify.trials` times in the true world (four
batches that stop once the verdict is clear, Bonferroni-corrected); with `verify.required`, a
path whose Clopper-Pearson upper bound exceeds Δ is not returned: the target the bound must
meet shrinks by Δ / upper and the allocation reruns, at most `verify.rounds` times (this
catches model error the bound cannot see). A path that failed a verification is never chosen
again: verifying the same path until one batch of executions passes it would spend the
verification's confidence once per try.

When the estimator itself executes the path in the verification's world (Monte Carlo,
`Steps.executes`), a second, separate test would only repeat the first with fewer executions.
There every path the allocation estimates is verified instead: up to `verify.trials` fresh
executions each, at confidence 1 - (1 - verify.confidence) / rounds, so that the shortest
path within the budget keeps `verify.confidence` over all the candidates (Bonferroni over the
rounds, each round's executions independent of the ones that chose it) and costs no
executions after the allocation.

It is an algorithm over the callables it is handed (`Steps`: plan at δ, bound a path, its
worst waypoint, execute it), so it imports neither the workflow that calls it nor the executor.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Generic, TypeVar, cast

import numpy as np

from ccgp_torch.config import PlanConfig, VerifyConfig
from ccgp_torch.config.planning import RiskModel
from ccgp_torch.errors import CcgpError, NoSolutionError, PlanningError, VerificationError
from ccgp_torch.planning.ompl import PlanResult
from ccgp_torch.planning.records import AllocationRecord, VerificationRecord
from ccgp_torch.planning.risk import ObservedRisk, PathRisk, observe_until
from ccgp_torch.seeds import verification_seed

MAX_DELTA = 0.49  # a per-state delta below 1/2 (c(delta) > 0)
VERIFY_LOOKS = 4  # batches of a verification, each a chance to stop early
REJECTED_STEP = 0.9  # a path that failed verification: replan at 0.9 x the delta it uses
LOOSE_HINT = (
    ", or estimate the risk by executions (risk_model: monte_carlo): the calibrated bound is "
    "loose (docs/results.md 10)"
)

V = TypeVar("V")  # the planner's validator, passed through untouched


@dataclass(frozen=True)
class Steps(Generic[V]):
    """What the allocation calls: `plan(delta)` plans once at a per-state delta (raising
    PlanningError when it cannot start), `bound(states, target)` is a path's risk (the
    estimator's bound; the target it must meet, for an estimator that spends more where the
    verdict is close), `worst(states)` the largest per-state P(d < 0) the model gives along it (the
    delta the path uses), `execute(states, count, seed)` gives (count,) success flags of
    executions in the true world; `executes` says whether `bound` is such executions too."""

    plan: Callable[[float], tuple[PlanResult, V]]
    bound: Callable[[np.ndarray, float], PathRisk]
    worst: Callable[[np.ndarray], float]
    execute: Callable[[np.ndarray, int, int], np.ndarray]
    executes: bool = False


@dataclass(frozen=True)
class BudgetSettings:
    """The budget and how to spend it (PlanConfig's risk fields; `planner` and `planner_budget`
    name the planner and its time for the errors)."""

    risk: float
    rounds: int
    tightness: float
    verify: VerifyConfig | None
    seed: int
    lowest_delta: float
    planner: str
    planner_budget: str
    risk_model: RiskModel = "calibrated"  # the estimator (auto resolved), for the errors' hint

    @classmethod
    def of(cls, config: PlanConfig, lowest_delta: float) -> BudgetSettings:
        """A plan config's budget settings; `lowest_delta` is the model's (min_delta)."""
        assert config.risk is not None, "a plan config without a path budget"
        return cls(
            risk=config.risk,
            rounds=config.risk_rounds,
            tightness=config.risk_tightness,
            verify=config.verify,
            seed=config.seed,
            lowest_delta=lowest_delta,
            planner=config.planner,
            planner_budget=config.budget,
            risk_model=config.risk_model,
        )


@dataclass(frozen=True)
class AllocationRound:
    """One planning round: its per-state delta, whether it found a path, the path's length and
    the model's bound on its risk (None when unsolved), and its planning time."""

    delta: float
    solved: bool
    length: float | None
    risk_bound: float | None
    planning_time_s: float

    def record(self) -> AllocationRecord:
        """This round as path.json and a sweep's row hold it (the record's keys are these
        fields: tests/test_budget.py)."""
        return cast(AllocationRecord, asdict(self))


@dataclass(frozen=True)
class Verification:
    """One verification of a path: `failures` of `trials` executions, the upper bound at
    `confidence`, whether it is within the budget, and whether these executions are the
    allocation's own estimate of the path (an executing estimator: module docstring) rather
    than executions after it."""

    delta: float
    trials: int
    failures: int
    risk_mc: float
    risk_mc_upper: float
    confidence: float
    passed: bool
    by_estimate: bool = False

    def record(self) -> VerificationRecord:
        """This verification as path.json and a sweep's row hold it (the same keys)."""
        return cast(VerificationRecord, asdict(self))


@dataclass(frozen=True)
class Allocation(Generic[V]):
    """What `plan_to_risk` returns: the path (the chosen one, or on failure the last round's,
    marked unsolved), its validator and allocated delta, its bound (None on failure), the
    rounds and verifications, and the failure (None when a path is returned). The result's
    planning time is that of every round and verification together."""

    result: PlanResult
    validator: V
    delta: float
    bound: PathRisk | None
    rounds: tuple[AllocationRound, ...]
    verification: tuple[Verification, ...]
    failure: CcgpError | None


@dataclass(frozen=True)
class _Candidate(Generic[V]):
    delta: float
    result: PlanResult
    validator: V
    bound: PathRisk


def plan_to_risk(settings: BudgetSettings, steps: Steps[V]) -> Allocation[V]:
    """Plan to the path budget settings.risk (module docstring).

    A failure (no path within the budget; no path that passed a required verification) is
    returned as the allocation's `failure` with result.solved False, so that callers still
    write what was tried.
    """
    budget, verify = settings.risk, settings.verify
    t0 = time.perf_counter()
    rounds: list[AllocationRound] = []
    if verify is not None and steps.executes:
        verifying = _verifying_each(settings, verify, steps)
        chosen, last, _ = _allocate(settings, verifying, budget, budget / 2, rounds, [])
        checks = [] if chosen is None else [_as_verification(chosen, verify)]
        target = budget
    else:
        chosen, last, checks, target = _allocate_then_verify(settings, steps, rounds)
    failure: CcgpError | None = None
    if chosen is None and not checks:
        failure = NoSolutionError(
            f"field 'risk': no path with a risk bound within {target:g} after {len(rounds)} "
            f"rounds of {settings.planner} ({settings.planner_budget} each; per-state deltas "
            f"{', '.join(f'{r.delta:.3g}' for r in rounds)}); raise risk, risk_rounds or time"
            + (LOOSE_HINT if settings.risk_model == "calibrated" else "")
        )
    elif verify is not None and verify.required and not checks[-1].passed:
        failure = VerificationError(
            f"field 'verify': no path passed verification in {len(checks)} round(s) (last: "
            f"{checks[-1].failures} of {checks[-1].trials} executions failed, upper bound "
            f"{checks[-1].risk_mc_upper:.4f} > risk {budget:g}); raise risk or verify.rounds"
        )
    bound = None
    if failure is None and chosen is not None:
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
    return Allocation(result, validator, delta, bound, tuple(rounds), tuple(checks), failure)


def _allocate_then_verify(
    settings: BudgetSettings, steps: Steps[V], rounds: list[AllocationRound]
) -> tuple[_Candidate[V] | None, tuple[PlanResult, V, float], list[Verification], float]:
    """Allocate to the model's bound, then verify the chosen path by fresh executions; with
    `verify.required`, tighten the target and allocate again after a failure (module
    docstring). Returns the chosen path (None if none), the last round's plan, the
    verifications and the last target."""
    budget, verify = settings.risk, settings.verify
    target, delta = budget, budget / 2
    checks: list[Verification] = []
    rejected: list[np.ndarray] = []  # the paths that failed a verification
    for v in range(verify.rounds if verify is not None and verify.required else 1):
        chosen, last, delta = _allocate(settings, steps, target, delta, rounds, rejected)
        if chosen is None or verify is None:
            break
        check = _verify(settings, verify, steps, chosen, v)
        checks.append(check)
        if check.passed or not verify.required:
            break
        rejected.append(chosen.result.states)
        # The model was optimistic by at least this factor on this path: ask more of its bound.
        target *= budget / check.risk_mc_upper
        delta = chosen.delta * budget / check.risk_mc_upper
    return chosen, last, checks, target


def _verifying_each(settings: BudgetSettings, verify: VerifyConfig, steps: Steps[V]) -> Steps[V]:
    """`steps` whose bound verifies each path it is asked about: up to verify.trials fresh
    executions (their own seeds, one draw a path) in VERIFY_LOOKS batches, at confidence
    1 - (1 - verify.confidence) / rounds (module docstring)."""
    confidence = 1 - (1 - verify.confidence) / settings.rounds
    draws = itertools.count()

    def verified(states: np.ndarray, target: float) -> PathRisk:
        return _executions(settings, steps, states, verify.trials, target, confidence, next(draws))

    return replace(steps, bound=verified)


def _executions(
    settings: BudgetSettings,
    steps: Steps[V],
    states: np.ndarray,
    trials: int,
    target: float,
    confidence: float,
    draw: int,
) -> ObservedRisk:
    """Up to `trials` executions of the path against `target`, in VERIFY_LOOKS batches
    (risk.observe_until), with the verification seeds of draw `draw`."""

    def run(count: int, look: int) -> np.ndarray:
        return steps.execute(states, count, verification_seed(settings.seed, draw, look))

    return observe_until(run, trials, VERIFY_LOOKS, target, confidence)


def _as_verification(chosen: _Candidate[V], verify: VerifyConfig) -> Verification:
    """The chosen path's own executions as its verification (it passed: its bound is within
    the budget); the confidence is the allocation's over all its candidates."""
    seen = chosen.bound
    assert isinstance(seen, ObservedRisk)  # (_verifying_each's bound)
    return Verification(
        chosen.delta,
        seen.trials,
        seen.failures,
        seen.rate,
        seen.upper,
        verify.confidence,
        True,
        True,
    )


def _allocate(
    settings: BudgetSettings,
    steps: Steps[V],
    target: float,
    delta: float,
    rounds: list[AllocationRound],
    rejected: list[np.ndarray],
) -> tuple[_Candidate[V] | None, tuple[PlanResult, V, float], float]:
    """Iterative risk allocation to `target`, from `delta`, appending to `rounds`: the shortest
    path whose bound is <= target and that is not one of the `rejected` paths (None if none),
    the last round's plan, and the delta a further round would start from.

    Raises:
        PlanningError: no round could plan at all (e.g. the start fails every delta tried).
    """
    lowest = settings.lowest_delta * (1 + 1e-9)
    best: _Candidate[V] | None = None
    last: tuple[PlanResult, V, float] | None = None
    error: PlanningError | None = None
    low, high = 0.0, 1.0  # deltas known too low (no path, or a needlessly safe one) / too high
    previous = None  # the last round's path
    for _ in range(settings.rounds):
        delta = float(np.clip(delta, lowest, MAX_DELTA))
        result: PlanResult | None
        try:
            result, validator = steps.plan(delta)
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
        path_bound = steps.bound(result.states, target)
        bound = path_bound.bound
        rounds.append(AllocationRound(delta, True, result.length, bound, result.planning_time_s))
        fresh = not any(np.array_equal(result.states, path) for path in rejected)
        if fresh and bound <= target and (best is None or result.length < best.result.length):
            best = _Candidate(delta, result, validator, path_bound)
        if fresh and settings.tightness * target <= bound <= target:
            break
        if bound == 0.0 or (bound > target and delta <= lowest):
            break  # nothing to rescale by, or no lower delta to try
        same = previous is not None and np.array_equal(previous, result.states)
        if fresh and bound < target and same:
            break  # a higher delta gave the same path: the planner has no riskier one to give
        previous = result.states
        if bound > target or not fresh:
            high = min(high, delta)
            # Rescale the delta the path uses (its worst waypoint's probability): a delta
            # above it would accept the same path again. A rejected path steps below it.
            scale = target / bound if fresh else REJECTED_STEP
            delta = _between(min(delta, steps.worst(result.states)) * scale, low, high)
        else:
            low = max(low, delta)
            delta = _between(delta * target / bound, low, high)
    if last is None:
        assert error is not None  # every round raised
        raise error
    return best, last, delta


def _between(delta: float, low: float, high: float) -> float:
    """`delta` if it lies strictly between the deltas known too low and too high, else their
    geometric mean (bisection in log delta once both ends are known)."""
    if low < delta < high or low == 0.0 or high == 1.0:
        return delta
    return float(np.sqrt(low * high))


def _verify(
    settings: BudgetSettings,
    verify: VerifyConfig,
    steps: Steps[V],
    chosen: _Candidate[V],
    round_: int,
) -> Verification:
    """Execute the chosen path up to verify.trials times (their own seeds) against the budget."""
    states, trials, budget = chosen.result.states, verify.trials, settings.risk
    observed = _executions(settings, steps, states, trials, budget, verify.confidence, round_)
    return Verification(
        chosen.delta,
        observed.trials,
        observed.failures,
        observed.rate,
        observed.upper,
        verify.confidence,
        observed.upper <= settings.risk,
    )
