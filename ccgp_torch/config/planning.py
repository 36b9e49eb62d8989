"""Schemas of planning: validators, verification, planner settings, the plan config."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import Field, model_validator

from ccgp_torch.config.base import GOAL_THRESHOLD, WAYPOINT_SPACING, Frozen, kind_union
from ccgp_torch.config.robots import LinearRobotConfig, RobotConfig
from ccgp_torch.config.stages import StageConfig

# The path-risk estimators (PlannerSettings.risk_model).
RiskModel = Literal["auto", "calibrated", "gaussian", "monte_carlo"]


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


if TYPE_CHECKING:  # what the tagged union validates to
    ValidatorConfig = (
        DenseValidatorConfig
        | ShgoValidatorConfig
        | CertifiedValidatorConfig
        | GeometricValidatorConfig
    )
else:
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
        "at the first whose upper bound is within the budget (or once none could be). With "
        "risk_model monte_carlo every path the allocation estimates gets these, fresh, and they "
        "are its verification: no executions follow.",
    )
    confidence: float = Field(
        0.95,
        gt=0,
        lt=1,
        description="Confidence of the verdict (each batch's Clopper-Pearson bound at 1 - (1 - "
        "confidence) / 4, Bonferroni over the four looks; with monte_carlo also over the "
        "risk_rounds paths estimated).",
    )
    required: bool = Field(
        False,
        description="Return only a path whose upper bound is <= risk: else tighten the "
        "allocation and replan (at most `rounds` times), then fail with exit code 4 (with "
        "monte_carlo a returned path has always passed).",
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
    risk_model: RiskModel = Field(
        "auto",
        description="The path-risk estimator the budget plans to and the plan reports: "
        "monte_carlo (executions in the plan's world: 1000, their 95 % upper bound; up to 4000 "
        "near the budget), or Boole's bound over the tracker's steps with the calibrated "
        "(conformal) per-step probabilities, or with the GP's Gaussian Phi(-E[d] / sqrt(V)) "
        "(docs/results.md 10). auto = monte_carlo where executions run compiled (the linear "
        "robot and the Dubins car in a world of boxes and circles, an arm of spheres and "
        "cylinders in a scene), calibrated elsewhere.",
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
    goal_threshold: float = Field(GOAL_THRESHOLD, gt=0, description="Goal region radius, metres.")
    field_resolution: int = Field(
        120, ge=8, le=2000, description="Pixels per side of the logged g-field image."
    )
    trials: int = Field(
        100, ge=0, description="Executions of the planned path with the noisy robot (0 = none)."
    )
    robot: RobotConfig = Field(
        LinearRobotConfig(), description="The robot that executes the path in the trials."
    )
    other_robot: Literal["refuse", "warn"] = Field(
        "refuse",
        description="A checkpoint trained for this kind of robot with other noise, controller "
        "or geometry: refuse it (its distances are another robot's), or plan with it, warn "
        "and record the differences in path.json (to study a misspecified model).",
    )
    waypoint_spacing: float = Field(
        WAYPOINT_SPACING,
        gt=0,
        description="Spacing of the waypoints the tracker follows in the trials, m.",
    )

    @model_validator(mode="after")
    def _verify_needs_a_budget(self) -> PlanConfig:
        if self.verify is not None and self.risk is None:
            raise ValueError("verify needs a path budget: set risk (e.g. risk: 0.05)")
        return self
