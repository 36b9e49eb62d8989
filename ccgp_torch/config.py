"""Pydantic models of every YAML file, and the one loader that reads them.

Config flows one way: YAML (+ `--set a.b=value` overrides) -> a frozen, validated model ->
plain constructor arguments. Library code never reads YAML; only `load_config` does.
Paths inside a YAML file are resolved relative to that file.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar, Union

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from ccgp_torch.errors import ConfigError

FORMAT_VERSION = 1


class Frozen(BaseModel):
    """Base of all config models: immutable, unknown keys rejected, no NaN or infinite numbers
    (a world with a NaN coordinate would otherwise be collected and then blamed on its data)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


def _resolve_path(value: Path | None, info: ValidationInfo) -> Path | None:
    """Resolve a relative path against the directory of the YAML file that names it."""
    base = (info.context or {}).get("base_dir")
    if value is None:
        return None
    value = value.expanduser()
    if base is not None and not value.is_absolute():
        value = Path(base) / value
    return value.resolve() if base is not None else value


# --------------------------------------------------------------------------- worlds
def kind_union(default: str, *models: type[BaseModel]) -> Any:
    """A union of config models told apart by their `kind` field, where a mapping without one
    is the `default` kind (so `--set robot.motion_noise=0.2` works on a config that names no
    robot, as its default robot is that kind)."""

    def kind_of(value: Any) -> str:
        return (
            value.get("kind", default) if isinstance(value, dict) else getattr(value, "kind", None)
        )

    tagged = tuple(Annotated[m, Tag(m.model_fields["kind"].default)] for m in models)
    return Annotated[Union[tagged], Discriminator(kind_of)]  # noqa: UP007 (a runtime tuple)


class BoxSpec(Frozen):
    type: Literal["box"]
    center: tuple[float, float] = Field(description="Box centre (x, y), metres.")
    size: tuple[Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)]] = Field(
        description="Full width and height, metres."
    )


class CircleSpec(Frozen):
    type: Literal["circle"]
    center: tuple[float, float] = Field(description="Circle centre (x, y), metres.")
    radius: float = Field(gt=0, description="Radius, metres.")


class MeshSpec(Frozen):
    """A mesh (STL, OBJ, PLY, ...) cut at the robot's height: walls, furniture, a scan."""

    type: Literal["mesh"]
    path: Path = Field(description="Mesh file, relative to the world YAML.")
    height: float = Field(0.25, description="Height of the horizontal cut the robot sees, m.")

    _resolve = field_validator("path")(_resolve_path)


ObstacleSpec = Annotated[BoxSpec | CircleSpec | MeshSpec, Field(discriminator="type")]


class RandomObstacles(Frozen):
    """Random obstacles added to the listed ones (the paper: 1x1 boxes, r=0.5 circles)."""

    boxes: int = Field(0, ge=0, description="Number of random boxes.")
    circles: int = Field(0, ge=0, description="Number of random circles.")
    seed: int = Field(0, ge=0, description="Seed of the world generator.")
    box_size: float = Field(1.0, gt=0, description="Side of each random box, metres.")
    circle_radius: float = Field(0.5, gt=0, description="Radius of each random circle, metres.")
    center_low: float = Field(0.5, description="Lower bound of the uniform centre coordinates.")
    center_high: float = Field(9.5, description="Upper bound of the uniform centre coordinates.")

    @model_validator(mode="after")
    def _check_range(self) -> RandomObstacles:
        if self.center_high <= self.center_low:
            raise ValueError("center_high must be greater than center_low")
        return self


class WorldConfig(Frozen):
    """A 2D world of axis-aligned boxes and circles."""

    format_version: Literal[1] = Field(FORMAT_VERSION, description="File format version.")
    bounds: tuple[tuple[float, float], tuple[float, float]] = Field(
        description="[[xmin, xmax], [ymin, ymax]], metres."
    )
    robot_radius: float = Field(0.0, ge=0, description="Radius of the robot disc, metres.")
    obstacles: tuple[ObstacleSpec, ...] = Field((), description="Listed obstacles.")
    random: RandomObstacles | None = Field(None, description="Random obstacles to add.")

    @field_validator("bounds")
    @classmethod
    def _nonempty_bounds(cls, v: tuple[tuple[float, float], ...]) -> Any:
        for axis, (lo, hi) in zip("xy", v, strict=True):
            if not hi > lo:
                raise ValueError(f"{axis} bounds are empty: max {hi} must exceed min {lo}")
        return v


# --------------------------------------------------------------------------- 3D scenes
Quaternion = tuple[float, float, float, float]
IDENTITY: Quaternion = (0.0, 0.0, 0.0, 1.0)


def _unit_quaternion(value: Quaternion) -> Quaternion:
    norm = math.sqrt(sum(c * c for c in value))
    if not 0.5 < norm < 2.0:  # a typo, not rounding: MoveIt writes unit quaternions
        raise ValueError(
            f"an orientation is a unit quaternion (x, y, z, w); {value} has norm {norm:.3g}"
        )
    return tuple(c / norm for c in value)


class Box3Spec(Frozen):
    type: Literal["box"]
    center: tuple[float, float, float] = Field(description="Box centre (x, y, z), metres.")
    size: tuple[
        Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)]
    ] = Field(description="Full extents along the box's own x, y, z, metres.")
    orientation: Quaternion = Field(
        IDENTITY, description="The box's rotation, a quaternion (x, y, z, w) as in ROS."
    )

    _unit = field_validator("orientation")(_unit_quaternion)


class SphereSpec(Frozen):
    type: Literal["sphere"]
    center: tuple[float, float, float] = Field(description="Sphere centre (x, y, z), metres.")
    radius: float = Field(gt=0, description="Radius, metres.")


class CylinderSpec(Frozen):
    type: Literal["cylinder"]
    center: tuple[float, float, float] = Field(description="Cylinder centre (x, y, z), metres.")
    radius: float = Field(gt=0, description="Radius, metres.")
    length: float = Field(gt=0, description="Length along the cylinder's own z axis, metres.")
    orientation: Quaternion = Field(
        IDENTITY, description="The cylinder's rotation, a quaternion (x, y, z, w) as in ROS."
    )

    _unit = field_validator("orientation")(_unit_quaternion)


SceneObstacle = Annotated[Box3Spec | SphereSpec | CylinderSpec, Field(discriminator="type")]


class RandomScene(Frozen):
    """Random boxes and spheres added to a scene's listed obstacles, centres uniform in a box."""

    boxes: int = Field(0, ge=0, description="Number of random boxes.")
    spheres: int = Field(0, ge=0, description="Number of random spheres.")
    seed: int = Field(0, ge=0, description="Seed of the scene generator.")
    box_size: float = Field(0.3, gt=0, description="Side of each random (cube) box, metres.")
    sphere_radius: float = Field(0.15, gt=0, description="Radius of each random sphere, metres.")
    center_low: tuple[float, float, float] = Field(description="Lower corner of the centres.")
    center_high: tuple[float, float, float] = Field(description="Upper corner of the centres.")
    min_base_clearance: float = Field(
        0.3, ge=0, description="Random obstacles keep this far from the robot base, metres."
    )

    @model_validator(mode="after")
    def _check_range(self) -> RandomScene:
        if any(h <= lo for lo, h in zip(self.center_low, self.center_high, strict=True)):
            raise ValueError("center_high must exceed center_low on every axis")
        return self


class SceneConfig(Frozen):
    """A 3D world of boxes and spheres, for robot arms (`kind: scene` tells it from a 2D world)."""

    format_version: Literal[1] = Field(FORMAT_VERSION, description="File format version.")
    kind: Literal["scene"] = Field(description="Marks a 3D scene.")
    obstacles: tuple[SceneObstacle, ...] = Field((), description="Listed obstacles.")
    random: RandomScene | None = Field(None, description="Random obstacles to add.")


class MoveItSceneConfig(Frozen):
    """A 3D scene read from a MoveIt PlanningScene YAML (its `world.collision_objects`: box,
    cylinder and sphere primitives with their poses), for arms."""

    format_version: Literal[1] = Field(FORMAT_VERSION, description="File format version.")
    kind: Literal["moveit"] = Field(description="Marks a MoveIt planning scene.")
    scene: Path = Field(description="The PlanningScene YAML, relative to this file.")

    _resolve = field_validator("scene")(_resolve_path)


# --------------------------------------------------------------------------- robots
class LinearRobotConfig(Frozen):
    """The paper's 2D linear point robot: x' = x + u + m, z = x' + n, KF + LQR."""

    kind: Literal["linear"] = Field("linear", description="Robot model.")
    motion_noise: float = Field(0.1, gt=0, description="Variance of m per axis, m^2.")
    observation_noise: float = Field(0.01, gt=0, description="Variance of n per axis, m^2.")
    initial_covariance: float = Field(
        0.0, ge=0, description="Variance of the initial state per axis, m^2."
    )
    state_weight: float = Field(10.0, gt=0, description="LQR state weight C (times I).")
    control_weight: float = Field(0.1, gt=0, description="LQR control weight D (times I).")
    control_limit: float = Field(0.75, gt=0, description="Each control component clipped to +-.")
    goal_tolerance: float = Field(0.5, gt=0, description="Goal reached within this, metres.")
    max_steps: int = Field(1500, gt=0, description="Steps before a rollout gives up.")


class DubinsRobotConfig(Frozen):
    """The paper's Dubins car: velocity motion model with noisy controls, EKF, LQR tracker."""

    kind: Literal["dubins"] = Field("dubins", description="Robot model.")
    dt: float = Field(0.05, gt=0, description="Time step, s (the paper's code: 1/20).")
    speed: float = Field(0.5, gt=0, description="Constant forward speed v, m/s.")
    turning_radius: float = Field(
        0.5, gt=0, description="Minimum turning radius; the tracker clips |w| to speed / this."
    )
    control_noise: tuple[float, float, float] = Field(
        (0.1, 0.1, 0.030461741978670857),
        description="Variances of the noise on (v, w, final rotation gamma) per step; the "
        "paper's code: (0.1, 0.1, (10 deg)^2).",
    )
    observation_noise: tuple[float, float, float] = Field(
        (0.1, 0.1, 0.007615435494667714),
        description="Variances of the (x, y, theta) observation noise; (0.1, 0.1, (5 deg)^2).",
    )
    lateral_weight: float = Field(10.0, gt=0, description="LQR weight of the cross-track error.")
    heading_weight: float = Field(1.0, gt=0, description="LQR weight of the heading error.")
    control_weight: float = Field(0.1, gt=0, description="LQR weight of the turn-rate change.")
    goal_tolerance: float = Field(0.3, gt=0, description="Goal reached within this, metres.")
    max_steps: int = Field(4000, gt=0, description="Steps before a rollout gives up.")

    @field_validator("control_noise", "observation_noise")
    @classmethod
    def _nonnegative(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if min(v) < 0:
            raise ValueError(f"variances must be >= 0, got {v}")
        return v


class ArmRobotConfig(Frozen):
    """A serial arm from a URDF, in joint space: q' = q + u + m, z = q' + n, KF + LQR (the
    linear robot's model per joint); its collision geometry is the URDF's primitives."""

    kind: Literal["arm"] = Field("arm", description="Robot model.")
    urdf: str = Field(
        "planar_arm_3.urdf",
        description="URDF file: a path (relative to this file), or a name shipped in "
        "ccgp_torch/robots/urdf (planar_arm_3.urdf, arm_7dof.urdf, panda/panda_spherized.urdf).",
    )
    end_link: str | None = Field(None, description="Last link of the chain; null = the URDF's.")
    base_link: str | None = Field(None, description="First link of the chain; null = the root.")
    srdf: str | None = Field(
        None,
        description="MoveIt SRDF, a path or a shipped name as urdf (panda/panda.srdf): its "
        "disable_collisions pairs, and the chain of `group`.",
    )
    group: str | None = Field(
        None, description="An SRDF group whose chain is planned (sets base_link and end_link)."
    )
    held_joints: dict[str, float] = Field(
        {},
        description="Values of movable joints off the planned chain (e.g. the Panda's "
        "fingers), rad or m; unlisted ones are held at 0, within their limits.",
    )
    self_collision: bool = Field(
        False,
        description="Also keep the arm's links apart (fcl), except the SRDF's disabled pairs "
        "or, without an SRDF, links joined by a joint.",
    )
    motion_noise: float = Field(1e-3, gt=0, description="Variance of m per joint, rad^2.")
    observation_noise: float = Field(1e-4, gt=0, description="Variance of n per joint, rad^2.")
    initial_covariance: float = Field(
        0.0, ge=0, description="Variance of the initial joint angles, rad^2."
    )
    state_weight: float = Field(10.0, gt=0, description="LQR state weight C (times I).")
    control_weight: float = Field(0.1, gt=0, description="LQR control weight D (times I).")
    control_limit: float = Field(0.1, gt=0, description="Each joint step clipped to +-, rad.")
    goal_tolerance: float = Field(0.05, gt=0, description="Goal reached within this, rad.")
    max_steps: int = Field(1500, gt=0, description="Steps before a rollout gives up.")
    check_spacing: float = Field(
        0.02, gt=0, description="Largest joint step between checked configurations on a motion."
    )

    @field_validator("urdf", "srdf")
    @classmethod
    def _relative_to_the_yaml(cls, value: str | None, info: ValidationInfo) -> str | None:
        """A file beside the YAML that names it wins over one of that name in the working
        directory or shipped with the package (read_urdf, read_srdf)."""
        base = (info.context or {}).get("base_dir")
        if value is None or base is None or Path(value).expanduser().is_absolute():
            return value if value is None else str(Path(value).expanduser())
        beside = Path(base) / value
        return str(beside.resolve()) if beside.is_file() else value


RobotConfig = kind_union("linear", LinearRobotConfig, DubinsRobotConfig, ArmRobotConfig)


# --------------------------------------------------------------------------- stages
class StageConfig(Frozen):
    """Fields every stage config has: its world and its seed."""

    format_version: Literal[1] = Field(FORMAT_VERSION, description="File format version.")
    seed: int = Field(
        0, ge=0, description="One seed fixes worlds, rollouts, training and planning."
    )
    world: Path = Field(description="World YAML, relative to this config file.")

    _resolve_world = field_validator("world")(_resolve_path)


class CollectConfig(StageConfig):
    robot: RobotConfig = Field(LinearRobotConfig(), description="The noisy robot (linear, dubins).")
    samples: int = Field(2000, gt=0, description="State-distance pairs to collect.")
    label_state: Literal["estimate", "true"] = Field(
        "true",
        description="Whose position labels the distance: the estimator's (the paper) or the true "
        "(the one an execution collides with).",
    )
    label: Literal["state", "swept", "swept_noise"] = Field(
        "state",
        description="What labels a step: the signed distance at the state it ends in (the "
        "paper's), or the minimum over the segment it moved along, for steps that start free "
        "(swept: the event an execution counts as a collision; the arms' configs use it, "
        "whose steps sweep their links far). A swept label also holds the nominal motion's "
        "geometry, which depends on the direction the robot came from (the GP's state input "
        "averages over it) and which the validator checks along the edge again: for the planar "
        "robots it over-predicts and closes a 2 m doorway. swept_noise (the linear robot's "
        "config): the waypoint's map clearance plus what the noisy step sweeps beyond its "
        "nominal step (d_geom(w) + swept minimum - the minimum of d_geom from the previous "
        "target to w), the noise's part alone (docs/results.md, section 9.3).",
    )
    record_swept: bool = Field(
        False,
        description="Also record each step's swept minimum beside a state label (NaN for a "
        "step that starts in collision), for train's `calibration_label: swept`.",
    )
    focus: list[list[float]] = Field(
        [],
        description="States a share of the collection's paths start or end at (a task's start "
        "and goal, e.g. an MBM grasp): the noisy robot then spends steps where the task's "
        "executions do, hovering at a goal. With `pair_order: time` a batch's pairs are kept "
        "in time order up to `samples`, so keep `robots_per_batch` whole paths below `samples` "
        "pairs for the paths' ends to be kept (or take `pair_order: rollouts`). Empty: the "
        "paper's uniform random paths.",
    )
    focus_fraction: float = Field(
        0.5, ge=0, le=1, description="The share of paths anchored at a `focus` state."
    )
    line_margin: float = Field(
        2.0, ge=0, description="Random lines' endpoints are uniform over the bounds grown by this."
    )
    waypoint_spacing: float = Field(0.5, gt=0, description="Spacing of the tracked waypoints, m.")
    robots_per_batch: int = Field(100, gt=0, description="Robots rolled out at once.")
    pair_order: Literal["time", "rollouts"] = Field(
        "time",
        description="Which of a batch's pairs a shard keeps when the batch has more than it "
        "needs: `time`, every robot's first steps (a 1000-pair shard of 100 lines holds each "
        "line's first ~10; the order of every shipped result), or `rollouts`, whole rollouts "
        "one after another, as an execution makes them: its conformal quantiles cover whole "
        "rollouts within 0.6 points where `time`'s miss up to 1.4 (docs/results.md, 9.2).",
    )
    shard_size: int = Field(1000, gt=0, description="Pairs per dataset shard.")
    workers: int = Field(1, ge=1, description="Processes collecting shards (1 = in process).")

    @field_validator("label_state", mode="before")
    @classmethod
    def _yaml_true(cls, v: Any) -> Any:
        """YAML reads an unquoted `label_state: true` as a boolean; it means the true state."""
        return "true" if v is True else v


class TrainConfig(StageConfig):
    model: Literal["exact", "sgpr", "svgp"] = Field(
        "exact",
        description="GP model: exact, SGPR (sparse, full batch) or SVGP (sparse, minibatches).",
    )
    kernel: Literal["rbf", "fk"] = Field(
        "rbf",
        description="ScaleKernel(RBF with ARD) on the GP inputs, or the forward-kinematics kernel "
        "(an arm's: an isotropic RBF on its links' control points, Das & Yip).",
    )
    feature_map: Literal["auto", "identity", "se2"] = Field(
        "auto",
        description="GP inputs: the state, or (x, y, cos theta, sin theta) for (x, y, theta); "
        "auto = se2 for the Dubins car (ignored by kernel fk).",
    )
    prior_mean: Literal["constant", "zero", "geometric"] = Field(
        "geometric",
        description="The GP's prior mean: a learned constant; 0 m (the paper's code: GPy's "
        "default), so that states far from the data get P(d < 0) = 1/2; or geometric: the exact "
        "signed distance at the nominal state, from the world, with the GP modelling what the "
        "noise adds to it.",
    )
    calibration: Literal["none", "conformal"] = Field(
        "conformal",
        description="Quantiles of the chance constraint: Gaussian (erfinv), or split-conformal "
        "from the held-out pairs (a finite-sample guarantee P(d < E[d] - q sigma) <= delta on "
        "data like the collection's; needs held-out pairs and delta >= 1 / (held + 1)).",
    )
    calibration_bins: int = Field(
        1,
        ge=1,
        description="Conformal quantiles in this many bins of the predicted E[d] (equal "
        "numbers of held-out pairs; Mondrian conformal): the guarantee holds within each bin, "
        "near contact as well as far from it, and the chance constraint takes the largest "
        "bin's quantile (the path bound each state's own bin). 1: one quantile over all pairs.",
    )
    calibration_label: Literal["label", "swept"] = Field(
        "label",
        description="What the conformal scores compare E[d] with at the held-out pairs: the "
        "label the GP fits, or the step's swept minimum (a dataset collected with "
        "`record_swept`; steps that start in collision are left out), so that a model of the "
        "state's distance bounds the step's event.",
    )
    inducing_points: int = Field(
        100, gt=0, description="SGPR/SVGP: inducing points (learned; start at training states)."
    )
    optimizer: Literal["adam", "lbfgs"] = Field(
        "adam", description="Adam, or L-BFGS (exact and SGPR only: full-batch objectives)."
    )
    iterations: int = Field(
        150, gt=0, description="Optimiser steps (L-BFGS: at most) on the training objective."
    )
    learning_rate: float = Field(0.05, gt=0, description="Adam learning rate (L-BFGS step).")
    noise_floor: float = Field(
        1e-4,
        gt=0,
        description="Lower bound of the GP's noise variance, in the labels' units squared "
        "(m^2); GPyTorch's default. An arm's millimetre residuals sit at it (sd 1 cm): a lower "
        "floor fits them better by held-out NLL but makes the model bolder where the world is "
        "nearest (docs/results.md, section 11).",
    )
    batch_size: int = Field(1024, gt=0, description="SVGP: pairs per minibatch.")
    holdout_fraction: float = Field(
        0.2,
        ge=0,
        lt=1,
        description="Fraction of pairs held out (whole rollouts) for RMSE/NLL and calibration.",
    )
    train_rows: int | None = Field(
        None,
        gt=1,
        description="At most this many pairs (whole rollouts) fit the GP; the others are held "
        "out too. Collect more pairs than the GP should fit and the rest calibrate the conformal "
        "quantiles: a fit costs O(n^3) in its pairs, calibration O(n) (about 8000 held-out "
        "pairs put the coverage within a point of nominal; docs/results.md 9.2). null: "
        "1 - holdout_fraction of the pairs.",
    )
    device: Literal["auto", "cpu", "cuda"] = Field("auto", description="Where the GP runs.")
    dtype: Literal["float64", "float32"] = Field("float64", description="GP numerics dtype.")

    @model_validator(mode="after")
    def _optimizer_fits_model(self) -> TrainConfig:
        if self.model == "svgp" and self.optimizer == "lbfgs":
            raise ValueError("optimizer 'lbfgs' needs a full-batch objective; use adam for svgp")
        if self.calibration == "conformal" and self.holdout_fraction == 0 and not self.train_rows:
            raise ValueError(
                "calibration 'conformal' needs held-out pairs: holdout_fraction > 0 or train_rows"
            )
        if self.calibration_bins > 1 and self.calibration != "conformal":
            raise ValueError("calibration_bins > 1 needs calibration 'conformal'")
        if self.calibration_label == "swept" and self.calibration != "conformal":
            raise ValueError("calibration_label 'swept' calibrates conformal quantiles only")
        return self


class DenseValidatorConfig(Frozen):
    kind: Literal["dense"] = Field("dense", description="Validator: g sampled along the edge.")
    spacing: float = Field(0.02, gt=0, description="Distance between checked points, metres.")


class ShgoValidatorConfig(Frozen):
    kind: Literal["shgo"] = Field("shgo", description="Validator: the paper's SHGO minimum of g.")
    n: int | None = Field(
        None,
        gt=0,
        description="SHGO sampling points per iteration; null = SciPy's default, as the paper's "
        "call shgo(G, [(0, 1)], iters=10). The heavier setting n: 10, sampling_method: sobol "
        "spends about 20x more g-evaluations per edge.",
    )
    iters: int = Field(10, gt=0, description="SHGO iterations.")
    sampling_method: Literal["simplicial", "sobol", "halton"] = Field(
        "simplicial", description="SHGO sampling method (the paper's: SciPy's default, simplicial)."
    )


class CertifiedValidatorConfig(Frozen):
    kind: Literal["certified"] = Field(
        "certified", description="Validator: a Lipschitz proof that g >= c on the whole edge."
    )
    tol: float = Field(1e-6, gt=0, description="Accepted edges have h >= -tol everywhere, metres.")
    max_evaluations: int = Field(
        10_000, ge=2, description="Evaluations per edge before it is rejected as undecided."
    )


class GeometricValidatorConfig(Frozen):
    kind: Literal["geometric"] = Field(
        "geometric", description="Validator: the baselines' plain collision check, no GP."
    )


ValidatorConfig = kind_union(
    "certified",
    DenseValidatorConfig,
    ShgoValidatorConfig,
    CertifiedValidatorConfig,
    GeometricValidatorConfig,
)


class VerifyConfig(Frozen):
    """Verification of a planned path by executions in the true world (with `risk`)."""

    trials: int = Field(
        1000,
        gt=0,
        description="Executions of the path that verify it, at most: four batches, stopping "
        "at the first whose upper bound is within the budget (or once none could be).",
    )
    confidence: float = Field(
        0.95,
        gt=0,
        lt=1,
        description="Confidence of the verdict (each batch's Clopper-Pearson bound at 1 - (1 - "
        "confidence) / 4, Bonferroni over the four looks).",
    )
    required: bool = Field(
        False,
        description="Return only a path whose upper bound is <= risk: else tighten the "
        "allocation and replan (at most `rounds` times), then fail with exit code 4.",
    )
    rounds: int = Field(3, ge=1, description="Verification rounds at most (with required).")


class PlannerSettings(Frozen):
    """How a path is planned: the fields a plan config and a sweep's planner share."""

    planner: str = Field("RRT", description="OMPL geometric planner by name (RRT, RRTstar, ...).")
    time: float = Field(
        5.0, gt=0, description="Planning time budget, seconds (LQG-MP: per candidate)."
    )
    edges: int | None = Field(
        None,
        gt=0,
        description="Edge budget: stop after this many edge checks (the time budget still "
        "applies). Unlike time, it gives the same plan on any machine and backend; null = "
        "time only.",
    )
    range: float | None = Field(None, gt=0, description="Planner step size; None = OMPL default.")
    validator: ValidatorConfig = Field(
        CertifiedValidatorConfig(),
        description="The edge check: certified, dense, shgo or geometric.",
    )
    variance: Literal["predictive", "latent"] = Field(
        "predictive", description="V[d]: latent + noise (the paper's GPy code) or latent only."
    )
    device: Literal["auto", "cpu", "cuda"] = Field("cpu", description="Where prediction runs.")
    inducing: int | None = Field(
        None,
        ge=1,
        description="Plan with an SGPR frozen from the exact checkpoint on this many of its "
        "training inputs (greedy pivoted Cholesky), O(m^2) a prediction instead of O(n^2); "
        "refused when it loses more than 0.05 nats of held-out NLL a pair. null = the "
        "checkpoint's model.",
    )
    threads: int | None = Field(
        1,
        ge=1,
        description="torch and BLAS threads while planning. Its matrices are tiny: more "
        "threads gain little, and lose much on a shared machine (benchmarks/shared_machine.py)"
        "; null = torch's default.",
    )

    risk_rounds: int = Field(
        6, ge=1, description="With risk: planning rounds of the risk allocation at most."
    )
    risk_tightness: float = Field(
        0.7,
        gt=0,
        le=1,
        description="With risk: stop reallocating once the bound is in [tightness * risk, "
        "risk] (a bound far below the budget means a needlessly long path).",
    )
    risk_model: Literal["calibrated", "gaussian"] = Field(
        "calibrated",
        description="The per-step collision probability in the path's risk bound: the "
        "calibrated (conformal) fraction of held-out scores, or the GP's Gaussian "
        "Phi(-E[d] / sqrt(V)), tighter where the model is right (docs/results.md 10.1).",
    )
    verify: VerifyConfig | None = Field(
        None, description="With risk: verify the path by executions (null = the bound only)."
    )

    @property
    def budget(self) -> str:
        """The planning budget in words: `10.0 s`, or `10.0 s or 400 edge checks`."""
        return f"{self.time} s" + (f" or {self.edges} edge checks" if self.edges else "")


class PlanConfig(PlannerSettings, StageConfig):
    start: tuple[float, ...] = Field(
        description="Start state: (x, y) m; (x, y, theta) m, rad for the Dubins car; the joint "
        "angles, rad, for an arm.",
        min_length=1,
    )
    goal: tuple[float, ...] = Field(description="Goal state, as the start.", min_length=1)
    delta: float = Field(0.05, gt=0, lt=0.5, description="Allowed P(d < 0) at every state.")
    risk: float | None = Field(
        None,
        gt=0,
        lt=1,
        description="The path's collision budget (the whole execution); null = plan to delta "
        "per state. With risk, delta is ignored: the per-state allocation starts at risk / 2 "
        "and is rescaled by risk / risk_bound between rounds.",
    )
    goal_threshold: float = Field(0.05, gt=0, description="Goal region radius, metres.")
    field_resolution: int = Field(
        120, ge=8, le=2000, description="Pixels per side of the logged g-field image."
    )
    trials: int = Field(
        100, ge=0, description="Executions of the planned path with the noisy robot (0 = none)."
    )
    robot: RobotConfig = Field(
        LinearRobotConfig(), description="The robot that executes the path in the trials."
    )
    waypoint_spacing: float = Field(
        0.5, gt=0, description="Spacing of the waypoints the tracker follows in the trials, m."
    )

    @model_validator(mode="after")
    def _verify_needs_a_budget(self) -> PlanConfig:
        if self.verify is not None and self.risk is None:
            raise ValueError("verify needs a path budget: set risk (e.g. risk: 0.05)")
        return self


# --------------------------------------------------------------------------- experiments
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

    _resolve_world = field_validator("world")(_resolve_path)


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
    goal_threshold: float = Field(0.05, gt=0, description="Goal region radius for planning, m.")
    waypoint_spacing: float = Field(0.5, gt=0, description="Tracked waypoint spacing, m.")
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


# --------------------------------------------------------------------------- loading
Model = TypeVar("Model", bound=BaseModel)


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split `a.b=value` into (["a", "b"], value), the value parsed as YAML."""
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set {text!r}: expected key=value, e.g. --set delta=0.01")
    try:
        value = yaml.safe_load(raw) if raw else ""
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {text!r}: the value is not valid YAML ({exc})") from None
    return key.split("."), value


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Return a copy of `data` with each `a.b=value` override set (validated later)."""
    data = dict(data)
    for text in overrides:
        keys, value = parse_override(text)
        node = data
        for key in keys[:-1]:
            child = node.get(key)
            child = dict(child) if isinstance(child, dict) else {}
            node[key] = child
            node = child
        node[keys[-1]] = value
    return data


def _as_written(data: Any, loc: tuple) -> str:
    """A pydantic error location as the user wrote the key: without the tags pydantic adds for
    a discriminated union (validator.certified.spacing -> validator.spacing)."""
    keys, node = [], data
    for i, part in enumerate(loc):
        in_dict = isinstance(node, dict) and part in node
        in_list = isinstance(node, list | tuple) and isinstance(part, int) and part < len(node)
        if in_dict or in_list:
            node = node[part]
        elif i < len(loc) - 1:  # a union's tag (the last part may be a missing field)
            continue
        keys.append(str(part))
    return ".".join(keys) or "(top level)"


def _validation_error(path: Path | str, data: Any, exc: ValidationError) -> ConfigError:
    lines, fields = [f"{path}: invalid configuration"], []
    for err in exc.errors():
        field = _as_written(data, err["loc"])
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown field (check its spelling; see the config reference in README.md)"
        elif "input" in err and err["type"] != "missing" and err["loc"]:
            msg = f"{msg} (got {err['input']!r})"
        lines.append(f"  field '{field}': {msg}")
        fields.append((field, msg))
    one = fields[0] if len(fields) == 1 else (None, None)
    return ConfigError("\n".join(lines), *one)


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping, or raise ConfigError naming the file."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of fields, got {type(data).__name__}")
    return data


def validate_config(
    model: type[Model], data: dict[str, Any], source: Path | str, base_dir: Path | None
) -> Model:
    """Validate a mapping against a config model; errors name the source and the field."""
    try:
        return model.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise _validation_error(source, data, exc) from None


def replace_fields(config: Model, source: str, **changes: Any) -> Model:
    """A copy of `config` with `changes`, validated again (pydantic's `model_copy` does not
    validate); an error names `source` and the field."""
    return validate_config(type(config), config.model_dump() | changes, source, None)


def load_config(model: type[Model], path: Path | str, overrides: list[str] = ()) -> Model:
    """Read a YAML file, apply `--set` overrides, and validate it against `model`."""
    path = Path(path)
    data = apply_overrides(read_yaml(path), list(overrides))
    return validate_config(model, data, path, path.resolve().parent)


def load_world_config(path: Path | str) -> WorldConfig | SceneConfig | MoveItSceneConfig:
    """Read and validate a world YAML file: a 2D world, a 3D scene (`kind: scene`), or a
    MoveIt planning scene (`kind: moveit`)."""
    path = Path(path)
    kind = read_yaml(path).get("kind")
    model = {"scene": SceneConfig, "moveit": MoveItSceneConfig}.get(kind, WorldConfig)
    return load_config(model, path)


def dump_config(config: BaseModel) -> str:
    """The resolved config as YAML, as written into every run directory."""
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
