"""Schemas of experiments: planners, sizes, start/goal sampling, setups."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from ccgp_torch.config.base import GOAL_THRESHOLD, WAYPOINT_SPACING, Frozen, _resolve_path
from ccgp_torch.config.planning import PlanConfig, PlannerSettings
from ccgp_torch.config.robots import LinearRobotConfig, RobotConfig
from ccgp_torch.config.stages import StageConfig


class PlannerSpec(PlannerSettings):
    """One planner of an experiment: an OMPL planner with a validator, or LQG-MP (whose
    candidates are planned with `planner` and a plain collision check)."""

    name: str = Field(description="Label in tables and figures, e.g. CCGP-MP.")
    method: Literal["ompl", "lqg_mp"] = Field("ompl", description="OMPL planner or LQG-MP.")
    candidates: int = Field(100, gt=0, description="LQG-MP: RRT candidate paths.")
    budgeted: bool = Field(
        False, description="Plan to the size's risks (path budgets) instead of its deltas."
    )

    @property
    def uses_delta(self) -> bool:
        """Whether the plan depends on delta (the chance-constrained ones)."""
        return self.method == "ompl" and self.validator.kind != "geometric" and not self.budgeted


class ExperimentSize(Frozen):
    pairs: int = Field(gt=0, description="Random start/goal pairs.")
    trials: int = Field(gt=0, description="Executions per planned path.")
    deltas: tuple[Annotated[float, Field(gt=0, lt=0.5)], ...] = Field(
        description="Collision probabilities per state."
    )
    risks: tuple[Annotated[float, Field(gt=0, lt=1)], ...] = Field(
        (), description="Path collision budgets of the budgeted planners."
    )
    candidates: int | None = Field(None, gt=0, description="Overrides LQG-MP's candidates.")


class PairSampling(Frozen):
    """Where start/goal pairs come from: uniform over the bounds, or Gaussian about a point.

    Pairs are redrawn until both ends are `min_clearance` from obstacles, inside the bounds
    and `min_separation` apart.
    """

    start_mean: tuple[float, ...] | None = Field(
        None,
        description="Mean of the start (x, y) (a car's heading, if given, is used as is; an "
        "arm's joint angles); null = uniform over the bounds (an arm: its joint limits).",
    )
    start_std: float = Field(
        0.5, ge=0, description="Standard deviation of the start per axis, m or rad (0: fixed)."
    )
    goal_mean: tuple[float, ...] | None = Field(
        None, description="Mean of the goal, as the start's."
    )
    goal_std: float = Field(0.5, ge=0, description="Standard deviation of the goal per axis, m.")
    min_clearance: float = Field(
        0.5, ge=0, description="Start and goal at least this far from obstacles, metres."
    )
    min_separation: float = Field(
        5.0, ge=0, description="Start-goal distance at least, m (an arm: joint space, rad)."
    )


class Setup(Frozen):
    """One world + dataset + model of an experiment (e.g. one obstacle density, one label_state).

    Its data, model and cells live in `DIR/<name>/`; every setup plans the same planners.
    """

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$", description="Directory and label.")
    world: Path | None = Field(None, description="World YAML; null = the experiment's world.")
    collect_set: tuple[str, ...] = Field(
        (), description="`--set` overrides of the collect config, e.g. label_state=true."
    )
    train_set: tuple[str, ...] = Field((), description="`--set` overrides of the train config.")
    model: Path | None = Field(
        None,
        description="A trained checkpoint that plans in this setup's world instead of one "
        "collected and fitted for it (a model of a scene set: train's feature_map clearances), "
        "relative to this file.",
    )

    _resolve_world = field_validator("world", "model")(_resolve_path)


class ExperimentConfig(StageConfig):
    """A sweep over setups, start/goal pairs, delta and planners, each path executed N times.

    The experiment's world (or a setup's) replaces the world named by the collect and train
    configs, so that every stage of a setup uses one world.
    """

    collect: Path = Field(description="Collect config, relative to this file.")
    train: Path = Field(description="Train config, relative to this file.")
    planners: tuple[PlannerSpec, ...] = Field(description="The planners compared.")
    setups: tuple[Setup, ...] = Field(
        (Setup(name="main"),), min_length=1, description="Worlds / data variants compared."
    )
    pair_sampling: PairSampling = Field(PairSampling(), description="Start/goal distribution.")
    calibration: bool = Field(
        False,
        description="Record predicted P(d < 0) and observed collisions at every path waypoint.",
    )
    record_min_distances: bool = Field(
        False, description="Record every execution's minimum signed distance (a histogram)."
    )
    full: ExperimentSize = Field(
        ExperimentSize(pairs=200, trials=100, deltas=(0.01, 0.05, 0.1, 0.2)),
        description="The paper's size.",
    )
    quick: ExperimentSize = Field(
        ExperimentSize(pairs=2, trials=10, deltas=(0.05,), candidates=3),
        description="The size --quick runs (a minute or two).",
    )
    goal_threshold: float = Field(
        GOAL_THRESHOLD, gt=0, description="Goal region radius for planning, m."
    )
    waypoint_spacing: float = Field(
        WAYPOINT_SPACING, gt=0, description="Tracked waypoint spacing, m."
    )
    robot: RobotConfig = Field(LinearRobotConfig(), description="The executing robot.")
    workers: int = Field(1, ge=1, description="Processes running start/goal pairs.")

    def plan_config(
        self,
        spec: PlannerSpec,
        world: Path,
        start: tuple[float, ...],
        goal: tuple[float, ...],
        seed: int,
        delta: float | None,
        trials: int,
        risk: float | None = None,
    ) -> PlanConfig:
        """The plan config of one cell of the sweep: the planner's settings, this experiment's
        robot, goal region and waypoint spacing (a delta-free planner keeps the default delta,
        which it does not use)."""
        return PlanConfig(
            seed=seed,
            world=world,
            start=tuple(start),
            goal=tuple(goal),
            **({} if delta is None else {"delta": delta}),
            risk=risk,
            goal_threshold=self.goal_threshold,
            trials=trials,
            robot=self.robot,
            waypoint_spacing=self.waypoint_spacing,
            **{name: getattr(spec, name) for name in PlannerSettings.model_fields},
        )

    @model_validator(mode="after")
    def _lqg_mp_is_linear(self) -> ExperimentConfig:
        if self.robot.kind != "linear" and any(p.method == "lqg_mp" for p in self.planners):
            raise ValueError("LQG-MP is implemented for the linear robot only")
        budgeted = [p for p in self.planners if p.budgeted]
        if any(p.method != "ompl" or p.validator.kind == "geometric" for p in budgeted):
            raise ValueError("a budgeted planner needs an OMPL planner with a GP validator")
        unbudgeted = [p.name for p in self.planners if p.verify is not None and not p.budgeted]
        if unbudgeted:
            raise ValueError(f"planner {unbudgeted[0]!r} sets verify but is not budgeted: true")
        return self

    @field_validator("setups")
    @classmethod
    def _unique_names(cls, v: tuple[Setup, ...]) -> tuple[Setup, ...]:
        names = [s.name for s in v]
        if len(set(names)) != len(names):
            raise ValueError(f"setup names must be unique, got {names}")
        return v

    _resolve_collect = field_validator("collect")(_resolve_path)
    _resolve_train = field_validator("train")(_resolve_path)
