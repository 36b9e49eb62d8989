"""Planning to a path budget: the risk allocation and verification loop (ccgp_torch.planning.budget)
against planners and executions whose answers are known in closed form, and `ccgp plan
--risk` end to end."""

from __future__ import annotations

import json
from dataclasses import dataclass, fields, replace
from types import SimpleNamespace

import numpy as np
import pytest

from ccgp_torch.config import PlanConfig, VerifyConfig
from ccgp_torch.errors import NoSolutionError, VerificationError
from ccgp_torch.planning import budget
from ccgp_torch.planning.ompl import PlanResult
from ccgp_torch.planning.records import AllocationRecord, VerificationRecord
from tests.helpers import run_main


@dataclass
class FakeProblem:
    """A planner whose path at delta has a known bound, worst waypoint and true failure."""

    bound: callable  # delta -> the model's bound of the path planned at delta
    solvable_from: float = 0.0  # no path below this delta
    optimism: float = 1.0  # true failure = optimism * bound

    def plan(self, delta):
        solved = delta >= self.solvable_from
        result = PlanResult(
            states=np.array([[delta, 0.0], [1.0, 1.0]]),
            solved=solved,
            approximate=not solved,
            planning_time_s=0.01,
            tree_vertices=np.zeros((0, 2)),
            tree_edges=np.zeros((0, 2), dtype=np.int64),
            motion_checks=1,
            length=10.0 - 10 * delta,  # riskier paths are shorter
        )
        return result, None

    def path_bound(self, states, target):
        return SimpleNamespace(bound=self.bound(float(states[0, 0])))

    def worst(self, states):
        return 0.8 * float(states[0, 0])

    def execute(self, states, trials, seed):
        failures = round(trials * self.optimism * self.bound(float(states[0, 0])))
        return np.arange(trials) >= failures


def _plan(problem: FakeProblem, **fields) -> budget.Allocation:
    config = PlanConfig(world="w.yaml", start=(0.0, 0.0), goal=(1.0, 1.0), **fields)
    settings = budget.BudgetSettings.of(config, lowest_delta=0.0)
    steps = budget.Steps(problem.plan, problem.path_bound, problem.worst, problem.execute)
    return budget.plan_to_risk(settings, steps)


def test_a_bound_within_the_tight_band_stops_at_once():
    a = _plan(FakeProblem(bound=lambda d: 2 * d), risk=0.05)
    assert len(a.rounds) == 1 and a.failure is None
    assert a.delta == 0.025 and a.result.solved


def test_over_the_budget_rescales_the_delta_the_path_uses():
    # bound 4 delta: delta 0.025 -> 0.1; the path's worst waypoint 0.8 delta = 0.02 is
    # rescaled by 0.05 / 0.1 -> 0.01, whose bound 0.04 is in [0.7, 1] x 0.05.
    a = _plan(FakeProblem(bound=lambda d: 4 * d), risk=0.05)
    assert [r.delta for r in a.rounds] == pytest.approx([0.025, 0.01])
    assert a.delta == pytest.approx(0.01) and a.rounds[-1].risk_bound <= 0.05


def test_unsolvable_deltas_are_bisected_and_the_shortest_feasible_path_kept():
    a = _plan(FakeProblem(bound=lambda d: 1.2 * d, solvable_from=0.03), risk=0.05)
    rounds = a.rounds
    assert not rounds[0].solved and rounds[1].delta == pytest.approx(0.05)
    feasible = [r for r in rounds if r.solved and r.risk_bound <= 0.05]
    assert feasible and a.failure is None
    assert a.delta == max(r.delta for r in feasible)  # the shortest of them
    assert all(r.delta >= 0.03 or not r.solved for r in rounds)


def test_no_path_within_the_budget_is_a_no_solution_error():
    # never below 0.08
    a = _plan(
        FakeProblem(bound=lambda d: 10 * d + 0.08),
        risk=0.05,
        risk_rounds=4,
        risk_model="calibrated",
    )
    assert isinstance(a.failure, NoSolutionError)
    assert "field 'risk'" in str(a.failure) and "4 rounds" in str(a.failure)
    assert not a.result.solved and a.failure.exit_code == 3
    # The calibrated bound is loose: the error names the estimator by executions.
    assert "risk_model: monte_carlo" in str(a.failure)
    a = _plan(FakeProblem(bound=lambda d: 10 * d + 0.08), risk=0.05, risk_model="gaussian")
    assert "risk_model" not in str(a.failure)


def test_a_failed_verification_tightens_the_target_and_replans():
    # True failure 1.5 x the bound: the first path (bound 0.05) fails 7.5 % of the executions;
    # the target shrinks by 0.05 / upper until a path passes.
    verify = VerifyConfig(trials=4000, required=True, rounds=3)
    a = _plan(FakeProblem(bound=lambda d: 2 * d, optimism=1.5), risk=0.05, verify=verify)
    checks = a.verification
    assert [c.passed for c in checks] == [False] * (len(checks) - 1) + [True]
    assert len(checks) >= 2 and a.failure is None
    # ruled out at the third look: 225 failures of 4000 could no longer pass
    assert checks[0].trials == 3000 and checks[0].risk_mc == pytest.approx(0.075)
    assert checks[0].risk_mc_upper > 0.075
    assert checks[-1].risk_mc_upper <= 0.05 and a.delta < 0.025


def test_a_path_that_failed_verification_is_not_verified_again():
    # The planner returns one path at every delta, whose executions fail 8 % with the first
    # verification's seeds and never with later ones: retrying it until a batch passes would
    # spend the verification's confidence once per try, so the path is refused instead.
    # (Its bound follows the delta it was planned at, so the shrunk target is met again.)
    problem = FakeProblem(bound=lambda d: 2 * d)
    first_seeds = {budget.verification_seed(0, 0, look) for look in range(budget.VERIFY_LOOKS)}
    planned = []

    def plan(delta):
        planned.append(delta)
        result, validator = problem.plan(delta)
        return replace(result, states=np.array([[0.0, 0.0], [1.0, 1.0]])), validator

    def path_bound(states, target):
        return SimpleNamespace(bound=problem.bound(planned[-1]))

    def execute(states, trials, seed):
        return np.arange(trials) >= (round(0.08 * trials) if seed in first_seeds else 0)

    config = PlanConfig(
        world="w.yaml",
        start=(0.0, 0.0),
        goal=(1.0, 1.0),
        risk=0.05,
        verify=VerifyConfig(trials=1000, required=True, rounds=3),
    )
    settings = budget.BudgetSettings.of(config, lowest_delta=0.0)
    a = budget.plan_to_risk(settings, budget.Steps(plan, path_bound, problem.worst, execute))
    assert [c.passed for c in a.verification] == [False]
    assert isinstance(a.failure, VerificationError) and not a.result.solved
    assert "1 round(s)" in str(a.failure)


def _executing_problem(failure: float, seed: int, calls: list | None = None) -> budget.Allocation:
    """plan_to_risk with an estimator that executes (Steps.executes): every path, whatever its
    delta, fails with probability `failure`; `calls` collects each execution batch's seed."""
    problem = FakeProblem(bound=lambda d: 2 * d)

    def execute(states, trials, execution_seed):
        if calls is not None:
            calls.append((float(states[0, 0]), trials, execution_seed))
        return np.random.default_rng(execution_seed).random(trials) >= failure

    config = PlanConfig(
        world="w.yaml",
        start=(0.0, 0.0),
        goal=(1.0, 1.0),
        risk=0.05,
        seed=seed,
        verify=VerifyConfig(trials=400, required=True),
    )
    settings = budget.BudgetSettings.of(config, lowest_delta=0.0)
    steps = budget.Steps(problem.plan, None, problem.worst, execute, executes=True)
    return budget.plan_to_risk(settings, steps)


def test_an_executing_estimator_verifies_each_path_and_nothing_after():
    # Each estimated path gets its own fresh executions (the verification's seeds, one draw a
    # path); the chosen path's are its verification record, and none follow the allocation.
    calls = []
    a = _executing_problem(0.01, seed=3, calls=calls)
    assert a.failure is None and a.result.solved
    (check,) = a.verification
    drawn = {seed for _, _, seed in calls}
    assert len(drawn) == len(calls)  # no batch of executions is used twice
    expected = {
        budget.verification_seed(3, draw, look)
        for draw in range(len(a.rounds))
        for look in range(budget.VERIFY_LOOKS)
    }
    assert drawn <= expected
    chosen = [(trials, seed) for delta, trials, seed in calls if delta == a.result.states[0, 0]]
    assert check.trials == sum(trials for trials, _ in chosen) and check.passed
    assert check.confidence == 0.95 and check.risk_mc_upper <= 0.05


def test_verifying_each_path_keeps_the_confidence_over_all_the_candidates():
    # Every path fails 5.25 % > risk 5 %, and the allocation tries six of them: at 95 % each
    # (no correction) some path passes in about 10 % of the seeds (17 of these 200, checked); at
    # 1 - 5 % / rounds each, the returned path is over the budget in at most 5 %.
    accepted = sum(_executing_problem(0.0525, seed).failure is None for seed in range(200))
    assert accepted <= 10
    # ...and the correction costs little where the paths are safe: 2 % paths pass.
    assert all(_executing_problem(0.02, seed).failure is None for seed in range(20))


def test_verification_that_never_passes_is_a_verification_error():
    verify = VerifyConfig(trials=500, required=True, rounds=2)
    a = _plan(FakeProblem(bound=lambda d: 2 * d, optimism=40.0), risk=0.05, verify=verify)
    assert isinstance(a.failure, VerificationError)
    assert a.failure.exit_code == 4 and len(a.verification) == 2
    assert not a.result.solved and "field 'verify'" in str(a.failure)


def test_unrequired_verification_reports_and_returns_the_path():
    a = _plan(
        FakeProblem(bound=lambda d: 2 * d, optimism=3.0),
        risk=0.05,
        verify=VerifyConfig(trials=1000),
    )
    assert len(a.verification) == 1 and not a.verification[0].passed
    assert a.result.solved and a.failure is None


@pytest.mark.slow
def test_plan_with_a_risk_budget_end_to_end(tiny_run, tmp_path):
    """`ccgp plan --risk` on the tiny world: path.json holds the budget, the estimate within
    it, the allocation rounds, the verification, and the allocated delta."""
    c, model = tiny_run["configs"], tiny_run["dirs"]["model"]
    out = tmp_path / "plan"
    proc = run_main(
        "plan", str(c["plan"]), "--checkpoint", str(model), "--out", str(out),
        "--risk", "0.3", "--set", "verify.trials=300", "--set", "trials=50",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    path = json.loads((out / "path.json").read_text())
    assert path["risk"] == 0.3 and path["risk_bound"] <= 0.3 and path["solved"]
    rounds = path["allocation"]
    assert rounds[0]["delta"] == 0.15 and any(r["delta"] == path["delta"] for r in rounds)
    (check,) = path["verification"]
    assert check["trials"] in (75, 150, 225, 300)  # four looks of 75, stopping when clear
    assert 0 <= check["risk_mc"] <= check["risk_mc_upper"] <= 1
    # The linear robot's default estimator: executions in the world.
    assert "executions in the world collide" in proc.stdout and "budget 30 %" in proc.stdout


def test_verification_stops_at_the_first_look_that_decides():
    # A path failing 1 % passes at the first look of 250 (upper bound at 98.75 % < 5 %); one
    # failing 40 % is ruled out there too (even 750 more successes could not pass it).
    a = _plan(
        FakeProblem(bound=lambda d: 2 * d, optimism=0.2),
        risk=0.05,
        verify=VerifyConfig(trials=1000),
    )
    (check,) = a.verification
    assert check.trials == 250 and check.failures == 2 and check.passed
    a = _plan(
        FakeProblem(bound=lambda d: 2 * d, optimism=8.0),
        risk=0.05,
        verify=VerifyConfig(trials=1000),
    )
    (check,) = a.verification
    assert check.trials == 250 and check.failures == 100 and not check.passed


def test_verify_without_a_budget_is_a_config_error():
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="verify needs a path budget"):
        PlanConfig(world="w.yaml", start=(0.0, 0.0), goal=(1.0, 1.0), verify=VerifyConfig())


@pytest.mark.parametrize(
    "kind, record",
    [(budget.AllocationRound, AllocationRecord), (budget.Verification, VerificationRecord)],
)
def test_a_rounds_record_has_exactly_the_typed_records_keys(kind, record):
    assert [f.name for f in fields(kind)] == list(record.__annotations__)
