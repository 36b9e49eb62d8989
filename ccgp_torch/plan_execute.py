"""Plan one path and execute it: the one workflow behind `ccgp plan` and every cell of a sweep.

`load_predictor` opens a checkpoint for a plan config, checked against its world and robot.
`plan_and_execute` builds the validator the config names, plans with OMPL (`plan_once`; with
a path budget `risk`, the allocation rounds of ccgp_torch.budget), and `finish`es: executes a
solution `config.trials` times with the noisy robot, bounds its risk with the model and
evaluates g along the path; `lqg_mp_and_execute` does the same with the LQG-MP baseline as
the planner. Seeds follow ccgp_torch.seeds: OMPL from the config's seed, the executions from
execution_seed(seed). Files, pictures and recordings are the callers' (stages, sweep, viz/).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ccgp_torch.config import PlanConfig, ValidatorConfig
from ccgp_torch.devices import resolve_device
from ccgp_torch.errors import CcgpError, CheckpointError, ConfigError
from ccgp_torch.execution import TrialResults, execute_path
from ccgp_torch.gp import CheckpointMeta, GPModel, GPPredictor, freeze, load_checkpoint
from ccgp_torch.gp.checkpoint import read_calibration
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.gp.predictor import gaussian_nll
from ccgp_torch.lqg_mp import plan_lqg_mp
from ccgp_torch.planning import PlanResult, plan_path
from ccgp_torch.polylines import path_length
from ccgp_torch.risk import PathRiskBound, clopper_pearson_upper, path_risk_bound
from ccgp_torch.robots import Robot
from ccgp_torch.seeds import bound_seed, execution_seed
from ccgp_torch.validators import (
    CertifiedValidator,
    DenseValidator,
    GeometricValidator,
    ShgoValidator,
    Validator,
)
from ccgp_torch.worlds import Scene, World, world_mismatch

SPARSE_NLL_TOLERANCE = 0.05  # nats a held-out pair a sparse planning model may lose
REPORT_SPACING = 0.005  # metres (an arm: rad) between points where the path's g is reported
VALIDATORS = {"dense": DenseValidator, "shgo": ShgoValidator, "certified": CertifiedValidator}


def load_predictor(
    checkpoint: Path | str, config: PlanConfig, world: World | Scene, robot: Robot
) -> GPPredictor:
    """The frozen predictor of a checkpoint, on the config's device with its variance, after
    checking that the checkpoint was trained for this world and robot."""
    checkpoint = Path(checkpoint)
    model, meta = load_checkpoint(checkpoint, resolve_device(config.device))
    problems = []
    if meta.robot != config.robot.kind:
        problems.append(
            f"field 'robot': it was trained for the {meta.robot} robot, the plan config's is "
            f"the {config.robot.kind} robot"
        )
    elif meta.state_dim != robot.state_dim:
        problems.append(
            f"field 'state_dim': its states have {meta.state_dim} values, this "
            f"{config.robot.kind} robot's have {robot.state_dim}"
        )
    mismatch = world_mismatch(meta.world_hash, meta.world, world, config.world)
    if mismatch:
        problems.append(f"field 'world_hash': {mismatch}")
    if problems:
        raise CheckpointError(
            f"{checkpoint}/meta.json: trained for another problem: {'; '.join(problems)}. "
            "Train a model for this robot and world (or plan with the config it was trained for)"
        )
    predictive = config.variance == "predictive"
    return frozen_predictor(checkpoint, model, meta, world, robot, predictive, config.inducing)


def frozen_predictor(
    checkpoint: Path | str,
    model: GPModel,
    meta: CheckpointMeta,
    world: World | Scene,
    robot: Robot,
    include_noise: bool = True,
    inducing: int | None = None,
) -> GPPredictor:
    """A loaded checkpoint's model frozen with all its meta.json names: the feature map, the
    geometric prior mean (from this world and robot), the conformal calibration pairs; with
    `inducing`, as a sparse model of the exact one (kinds.freeze), refused when it loses more
    than SPARSE_NLL_TOLERANCE nats a pair of held-out NLL against it.

    Raises:
        ConfigError: a sparse model that loses too much.
    """
    geometric = GeometricMean(robot, world) if meta.prior_mean == "geometric" else None
    predictor = freeze(model, include_noise, meta.features(), geometric, inducing)
    predictor.label = meta.label
    if meta.calibration != "conformal":
        if inducing is not None:
            raise ConfigError(
                "field 'inducing': a sparse planning model is checked on the checkpoint's "
                "held-out pairs, which only a conformal checkpoint keeps (train with "
                "calibration: conformal)",
                "inducing",
            )
        return predictor
    calibration = read_calibration(checkpoint)  # the held-out pairs
    x, d = calibration.inputs.to(predictor.alpha), calibration.targets.to(predictor.alpha)
    cached = None
    if calibration.mean is not None:
        cached = (calibration.mean.to(x), calibration.latent_variance.to(x))
    if inducing is None:
        predictor.calibrate(x, d, cached, meta.calibration_bins)
        return predictor
    if cached is None:
        exact_nll = heldout_nll(freeze(model, include_noise, meta.features(), geometric), x, d)
    else:  # the same hyperparameters and variance setting, so the same noise
        exact_nll = gaussian_nll(cached[0], predictor.variance_from_latent(cached[1]), d)
    loss = heldout_nll(predictor, x, d) - exact_nll
    if loss > SPARSE_NLL_TOLERANCE:
        raise ConfigError(
            f"field 'inducing': {inducing} inducing points lose {loss:.3f} nats a pair of "
            f"held-out NLL against the exact GP (at most {SPARSE_NLL_TOLERANCE}); raise "
            "inducing, or plan with the exact model (inducing: null)",
            "inducing",
        )
    predictor.calibrate(x, d, bins=meta.calibration_bins)
    return predictor


def heldout_nll(predictor: GPPredictor, x: torch.Tensor, d: torch.Tensor) -> float:
    """The mean Gaussian negative log likelihood of distances d (n,) at states x (n, D)."""
    return gaussian_nll(*predictor.predict(x), d)


def build_validator(
    config: ValidatorConfig,
    predictor: GPPredictor,
    delta: float,
    world: World | Scene,
    robot: Robot,
) -> Validator:
    """The validator a plan config names, with its settings (geometric ignores delta)."""
    if config.kind == "geometric":
        return GeometricValidator(world, robot)
    return VALIDATORS[config.kind](predictor, delta, **config.model_dump(exclude={"kind"}))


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
        bound: the model's path risk bound (ccgp_torch.risk; None when there is no path).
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
    bound: PathRiskBound | None = None
    allocation: tuple[Any, ...] = ()
    verification: tuple[Any, ...] = ()
    failure: CcgpError | None = field(default=None, compare=False)

    @property
    def threshold_c(self) -> float:
        """c(delta) of the plan's delta."""
        return self.reporter.c

    @property
    def min_g(self) -> float | None:
        return float(self.reference_g.min()) if len(self.reference_g) else None

    def path_record(self) -> dict[str, Any]:
        """path.json: the path and what the model says of it."""
        config, result = self.config, self.result
        return {
            "states": result.states.tolist(),
            "solved": result.solved,
            "approximate": result.approximate,
            "delta": config.delta,
            "threshold_c": self.threshold_c,
            "quantile": "gaussian"
            if self.reporter.predictor.calibration_scores is None
            else "conformal",
            "planner": config.planner,
            "validator": config.validator.kind,
            "min_g": self.min_g,
            "planning_time_s": result.planning_time_s,
            "length": result.length,
            **self.risk_record(),
        }

    def risk_record(self) -> dict[str, Any]:
        """What is known of the path's risk: the budget (`risk`), the model's bound
        (`risk_bound`), the executions' failure rate (`risk_mc`: not reaching the goal
        collision-free) and its 95 % Clopper-Pearson upper bound (`risk_mc_upper`), and the
        allocation and verification rounds; each only where it applies."""
        record: dict[str, Any] = {}
        if self.config.risk is not None:
            record["risk"] = self.config.risk
        if self.bound is not None:
            record["risk_bound"] = self.bound.bound
        if self.trials is not None:
            trials = len(self.trials.success)
            failures = trials - int(self.trials.success.sum())
            record["risk_mc"] = failures / trials
            record["risk_mc_upper"] = clopper_pearson_upper(failures, trials)
        if self.allocation:
            record["allocation"] = [vars(r) for r in self.allocation]
        if self.verification:
            record["verification"] = [vars(v) for v in self.verification]
        return record

    def row(self) -> dict[str, Any]:
        """A sweep's row of this cell: solved, length, times, the path, executions."""
        result = self.result
        row: dict[str, Any] = {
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
            row.update(
                edges=self.validator.stats.edges, edge_time_ms=self.validator.stats.edge_time_ms
            )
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
    if config.risk is not None:
        from ccgp_torch.budget import plan_to_risk  # it calls back into this module

        return plan_to_risk(config, predictor, world, robot, progress)
    result, validator = plan_once(config, predictor, world, robot, progress)
    return finish(config, predictor, world, robot, result, validator)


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
    config: PlanConfig, candidates: int, predictor: GPPredictor, world: World, robot: Robot
) -> PlanOutcome:
    """LQG-MP's path (`candidates` paths planned with config.planner and a plain collision
    check, config.time seconds each), then its executions."""
    lqg = plan_lqg_mp(
        world,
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
    bound: PathRiskBound | None = None,
    **budget: Any,
) -> PlanOutcome:
    """The PlanOutcome of a planned path: its executions (when solved), the model's risk
    bound (`bound` when the caller has it already), and g along it; `budget` holds the
    allocation's records (PlanOutcome's fields)."""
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
    if bound is None and len(result.states):
        bound = plan_bound(config, predictor, robot, result.states)
    return PlanOutcome(
        config, result, validator, trials, reference, reference_g, reporter, bound, **budget
    )


def plan_bound(
    config: PlanConfig, predictor: GPPredictor, robot: Robot, states: np.ndarray
) -> PathRiskBound:
    """The model's risk bound of a planned path (risk.path_risk_bound) with the plan's
    tracker spacing, seed and per-step probabilities (`risk_model`)."""
    return path_risk_bound(
        predictor,
        robot,
        states,
        config.waypoint_spacing,
        bound_seed(config.seed),
        step_model=config.risk_model,
    )
