"""Plan one path and execute it: the one workflow behind `ccgp plan` and every cell of a sweep.

`plan_and_execute` builds the validator the config names, plans with OMPL (`plan_once`; with
a path budget `risk`, the allocation rounds of planning.budget, handed this module's planner,
bound and executor), and `finish`es: executes a solution `config.trials` times with the noisy
robot, bounds its risk with the model and evaluates g along the path; `lqg_mp_and_execute`
does the same with the LQG-MP baseline as the planner. Seeds follow ccgp_torch.seeds: OMPL from
the config's seed, the executions from execution_seed(seed). Files, pictures and recordings
are the callers' (stages, sweep, viz/).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ccgp_torch.config import PlanConfig, robot_differences
from ccgp_torch.errors import CcgpError, ConfigError
from ccgp_torch.gp.predictor import GPPredictor
from ccgp_torch.planning.budget import (
    AllocationRound,
    BudgetSettings,
    Steps,
    Verification,
    plan_to_risk,
)
from ccgp_torch.planning.execution import TrialResults, execute_path
from ccgp_torch.planning.lqg_mp import plan_lqg_mp
from ccgp_torch.planning.monte_carlo import (
    compiled_executions,
    execution_success,
    monte_carlo_risk,
)
from ccgp_torch.planning.ompl import PlanResult, plan_path
from ccgp_torch.planning.records import PathRecord, RiskRecord, RobotDifference, SweepRow
from ccgp_torch.planning.registry import build_validator
from ccgp_torch.planning.risk import ObservedRisk, PathRisk, path_risk_bound, waypoint_probability
from ccgp_torch.planning.validators import DenseValidator, Validator
from ccgp_torch.polylines import path_length
from ccgp_torch.robots import Robot
from ccgp_torch.robots.linear import LinearRobot
from ccgp_torch.robots.planar import plane
from ccgp_torch.seeds import bound_seed, execution_seed
from ccgp_torch.worlds import Scene, World

REPORT_SPACING = 0.005  # metres (an arm: rad) between points where the path's g is reported


@dataclass(frozen=True)
class PlanOutcome:
    """What planning and executing one path gave.

    Attributes:
        config: the plan config it ran.
        result: the planner's output (LQG-MP: its chosen candidate).
        validator: the planner's validator, with its counters (None for LQG-MP).
        trials: the executions of a solution (None when unsolved or config.trials = 0).
        reference: (M, D) the path (a solution or an approximate one) densified REPORT_SPACING
            apart (empty when the planner returned none).
        reference_g: (M,) g along it (the GP's view, for any planner).
        reporter: the dense validator that computed reference_g (counted apart from the
            planner's); pictures take their g-field from it.
        bound: the path's risk by the estimator `risk_model` names (executions' upper bound, or
            the model's Boole bound: plan_bound; None when there is no path).
        allocation: with `risk`, the rounds of the risk allocation (budget.AllocationRound).
        verification: with `risk` and `verify`, its rounds (budget.Verification).
        failure: with `risk`, why no path is returned (result.solved is then False); the
            stage raises it after writing its outputs.
    """

    config: PlanConfig
    result: PlanResult
    validator: Validator | None
    trials: TrialResults | None
    reference: np.ndarray
    reference_g: np.ndarray
    reporter: DenseValidator
    bound: PathRisk | None = None
    allocation: tuple[AllocationRound, ...] = ()
    verification: tuple[Verification, ...] = ()
    failure: CcgpError | None = field(default=None, compare=False)

    @property
    def threshold_c(self) -> float:
        """c(delta) of the plan's delta."""
        return self.reporter.c

    @property
    def quantile(self) -> str:
        """Which quantile c is: "gaussian" (erfinv) or "conformal" (held-out scores)."""
        return "gaussian" if self.reporter.predictor.calibration is None else "conformal"

    @property
    def observed(self) -> ObservedRisk | None:
        """What the executions show of the path's risk (None without executions)."""
        return None if self.trials is None else ObservedRisk.of(self.trials.success)

    @property
    def min_g(self) -> float | None:
        return float(self.reference_g.min()) if len(self.reference_g) else None

    def robot_differences(self) -> list[RobotDifference]:
        """The executing robot's settings that differ from those the model was trained for
        (a plan with `other_robot: warn`; load_predictor refuses them otherwise)."""
        trained, planned = self.reporter.predictor.trained_robot, self.config.robot
        if trained is None or trained.kind != planned.kind:
            return []
        return [
            RobotDifference(field=name, trained=was, planned=now)
            for name, was, now in robot_differences(trained, planned)
        ]

    def path_record(self) -> PathRecord:
        """path.json: the path and what the model says of it."""
        config, result = self.config, self.result
        record: PathRecord = {
            "states": result.states.tolist(),
            "solved": result.solved,
            "approximate": result.approximate,
            "delta": config.delta,
            "threshold_c": self.threshold_c,
            "quantile": self.quantile,
            "planner": config.planner,
            "validator": config.validator.kind,
            "min_g": self.min_g,
            "planning_time_s": result.planning_time_s,
            "length": result.length,
            **self.risk_record(),
        }
        differences = self.robot_differences()
        if differences:
            record["robot_differences"] = differences
        return record

    def risk_record(self) -> RiskRecord:
        """What is known of the path's risk: the budget (`risk`), the model's bound
        (`risk_bound`), the executions' failure rate (`risk_mc`: not reaching the goal
        collision-free) and its 95 % Clopper-Pearson upper bound (`risk_mc_upper`), and the
        allocation and verification rounds; each only where it applies."""
        record: RiskRecord = {}
        if self.config.risk is not None:
            record["risk"] = self.config.risk
        if self.bound is not None:
            record["risk_bound"] = self.bound.bound
        observed = self.observed
        if observed is not None:
            record["risk_mc"] = observed.rate
            record["risk_mc_upper"] = observed.upper
        if self.allocation:
            record["allocation"] = [r.record() for r in self.allocation]
        if self.verification:
            record["verification"] = [v.record() for v in self.verification]
        return record

    def row(self) -> SweepRow:
        """A sweep's row of this cell: solved, length, times, the path, executions."""
        result = self.result
        row: SweepRow = {
            "solved": result.solved,
            "length": result.length,
            "planning_time_s": result.planning_time_s,
            "states": result.states.tolist(),
            "min_g": self.min_g,
            **self.risk_record(),
        }
        if self.config.risk is not None:
            row["allocated_delta"] = self.config.delta
        if self.validator is not None:
            row["edges"] = self.validator.stats.edges
            row["edge_time_ms"] = self.validator.stats.edge_time_ms
        if self.trials is not None:
            row.update(self.trials.summary())
        return row


def plan_and_execute(
    config: PlanConfig,
    predictor: GPPredictor,
    world: World | Scene,
    robot: Robot,
    progress: bool = False,
) -> PlanOutcome:
    """Plan with the validator `config` names (to the path budget `config.risk` when it has
    one: budget.plan_to_risk), then `finish` the solution (if found).

    Raises:
        ConfigError: a start or goal with the wrong number of values for the robot.
        PlanningError: an unknown planner, or a start or goal that is invalid.
    """
    config = config.model_copy(update={"risk_model": risk_estimator(config, robot, world)})
    if config.risk is None:
        result, validator = plan_once(config, predictor, world, robot, progress)
        return finish(config, predictor, world, robot, result, validator)
    settings = BudgetSettings.of(config, predictor.min_delta)

    def plan_at(delta: float) -> tuple[PlanResult, Validator]:
        return plan_once(
            config.model_copy(update={"delta": delta}), predictor, world, robot, progress
        )

    def bound(states: np.ndarray, target: float) -> PathRisk:
        return plan_bound(config, predictor, world, robot, states, target)

    def worst(states: np.ndarray) -> float:
        spacing, model = config.waypoint_spacing, config.risk_model
        return float(waypoint_probability(predictor, robot, states, spacing, model)[1].max())

    def execute(states: np.ndarray, count: int, seed: int) -> np.ndarray:
        return execution_success(robot, world, states, config.waypoint_spacing, count, seed)

    steps = Steps(plan_at, bound, worst, execute, config.risk_model == "monte_carlo")
    allocation = plan_to_risk(settings, steps)
    return finish(
        config.model_copy(update={"delta": allocation.delta}),
        predictor,
        world,
        robot,
        allocation.result,
        allocation.validator,
        allocation.bound,
        allocation=allocation.rounds,
        verification=allocation.verification,
        failure=allocation.failure,
    )


def plan_once(
    config: PlanConfig,
    predictor: GPPredictor,
    world: World | Scene,
    robot: Robot,
    progress: bool = False,
) -> tuple[PlanResult, Validator]:
    """One OMPL plan at config.delta with the validator the config names."""
    for name in ("start", "goal"):
        if len(getattr(config, name)) != robot.state_dim:
            count = len(getattr(config, name))
            reason = (
                f"{count} value{'s' * (count != 1)}, but this {config.robot.kind} robot's "
                f"states have {robot.state_dim} ({robot.state_words})"
            )
            raise ConfigError(f"field '{name}': {reason}", name, reason)
    validator = build_validator(config.validator, predictor, config.delta, world, robot)
    result = plan_path(
        validator,
        robot.state_bounds(world),
        np.asarray(config.start),
        np.asarray(config.goal),
        planner=config.planner,
        time_limit=config.time,
        goal_threshold=config.goal_threshold,
        step_range=config.range,
        max_edges=config.edges,
        seed=config.seed,
        threads=config.threads,
        progress=progress,
        turning_radius=robot.turning_radius,
        bounds_name=robot.bounds_name,
    )
    return result, validator


def lqg_mp_and_execute(
    config: PlanConfig,
    candidates: int,
    predictor: GPPredictor,
    world: World | Scene,
    robot: Robot,
) -> PlanOutcome:
    """LQG-MP's path (`candidates` paths planned with config.planner and a plain collision
    check, config.time seconds each), then its executions. The linear point robot only."""
    if not isinstance(robot, LinearRobot):
        raise ConfigError("LQG-MP plans for the linear point robot only (robot.kind: linear)")
    lqg = plan_lqg_mp(
        plane(world),
        robot,
        np.asarray(config.start),
        np.asarray(config.goal),
        planner=config.planner,
        candidates=candidates,
        time_per_candidate=config.time,
        waypoint_spacing=config.waypoint_spacing,
        seed=config.seed,
    )
    found = len(lqg.states) > 0
    result = PlanResult(
        states=lqg.states,
        solved=found,
        approximate=False,
        planning_time_s=lqg.planning_time_s,
        tree_vertices=np.zeros((0, robot.state_dim)),
        tree_edges=np.zeros((0, 2), dtype=np.int64),
        motion_checks=0,
        length=path_length(lqg.states),
    )
    return finish(config, predictor, world, robot, result, None)


def finish(
    config: PlanConfig,
    predictor: GPPredictor,
    world: World | Scene,
    robot: Robot,
    result: PlanResult,
    validator: Validator | None,
    bound: PathRisk | None = None,
    allocation: tuple[AllocationRound, ...] = (),
    verification: tuple[Verification, ...] = (),
    failure: CcgpError | None = None,
) -> PlanOutcome:
    """The PlanOutcome of a planned path: its executions (when solved), the model's risk
    bound (`bound` when the caller has it already), and g along it; with a path budget, the
    allocation's rounds, verifications and failure (PlanOutcome's fields)."""
    trials = None
    if result.solved and config.trials:
        trials = execute_path(
            robot,
            world,
            result.states,
            config.trials,
            seed=execution_seed(config.seed),
            waypoint_spacing=config.waypoint_spacing,
        )
    reporter = DenseValidator(predictor, config.delta)
    reference = np.zeros((0, robot.state_dim))
    if len(result.states):
        reference = robot.reference_path(result.states, REPORT_SPACING)
    reference_g = reporter.g(reference) if len(reference) else np.zeros(0)
    if bound is None and result.solved:  # not of an approximate path short of the goal
        bound = plan_bound(config, predictor, world, robot, result.states)
    return PlanOutcome(
        config,
        result,
        validator,
        trials,
        reference,
        reference_g,
        reporter,
        bound,
        allocation,
        verification,
        failure,
    )


def plan_bound(
    config: PlanConfig,
    predictor: GPPredictor,
    world: World | Scene,
    robot: Robot,
    states: np.ndarray,
    target: float | None = None,
) -> PathRisk:
    """A planned path's risk by the estimator `risk_model` names: executions in the plan's
    world (monte_carlo.monte_carlo_risk; more of them near the allocation's `target`), or
    Boole's bound with the model's calibrated or Gaussian per-step probabilities
    (risk.path_risk_bound); the plan's tracker spacing, and its seed's bound seed."""
    seed, spacing = bound_seed(config.seed), config.waypoint_spacing
    model = risk_estimator(config, robot, world)
    if model == "monte_carlo":
        return monte_carlo_risk(robot, world, states, spacing, seed, target)
    return path_risk_bound(predictor, robot, states, spacing, seed, step_model=model)


def risk_estimator(config: PlanConfig, robot: Robot, world: World | Scene) -> str:
    """The estimator `risk_model` names, `auto` resolved: monte_carlo where the robot's
    executions in the world run compiled, calibrated Boole elsewhere."""
    if config.risk_model != "auto":
        return config.risk_model
    return "monte_carlo" if compiled_executions(robot, world) else "calibrated"
