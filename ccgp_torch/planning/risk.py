"""A path's collision risk: the model's bound over the steps the tracker takes, and what
executions show (the observed failure with its one-sided Clopper-Pearson bound; in looks
against a budget, observe_until). monte_carlo.py estimates a path's risk by executions.

The bound (`path_risk_bound`) is Boole's inequality over the execution's steps:

    P(some step collides) <= sum_t P(step t collides) = sum_k E[n_k] p_k,

where n_k counts the steps whose tracked target is waypoint k and p_k = P(d < 0 | target k) is
the GP's (calibrated) probability at that waypoint, or, for a model of `label: swept_noise`,
its largest along the step's nominal segment (`step_probability`). Assumptions, stated once:
- the per-step event is the one the labels measure: with `label: swept` it is the event an
  execution counts (a collision anywhere on the step's segment), and with `swept_noise` it is
  that event once the nominal segment's geometry is added back; with `label: state` (d < 0 at
  the step's end) it is a subset of it, and the bound can be optimistic;
- P(step t collides | target k) = p_k: the GP was trained on rollouts of the same tracker, whose
  steps towards a target are distributed as an execution's are;
- E[n_k] is the mean of R tracker rollouts of the robot's own noise model (no world: the
  tracker never looks at obstacles), a fixed seed, so the bound is deterministic.
Boole needs no independence between steps; it counts a collision that lasts two steps twice,
which is where its slack comes from.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from scipy.stats import beta, binom

from ccgp_torch.gp import GPPredictor
from ccgp_torch.robots import Robot
from ccgp_torch.robots.dubins import wrap_angle

BOUND_ROLLOUTS = 256  # tracker rollouts behind E[n_k]; the bound's relative noise ~ 1/sqrt(256 K)
STEP_POINTS = 9  # points of a tracker step's nominal segment that step_probability takes


class PathRisk(Protocol):
    """What the allocation reads of a path's risk: `bound`, the probability it plans to keep
    under the budget (PathRiskBound: Boole's; ObservedRisk: executions' upper bound)."""

    @property
    def bound(self) -> float: ...


@dataclass(frozen=True)
class PathRiskBound:
    """The model's path risk: `bound` = sum_k visits[k] * p[k] (clipped to 1 when reported).

    Attributes:
        waypoints: (K, D) the tracker's reference path (robot.reference_path).
        p: (K,) P(the step collides | target waypoint k), from the GP.
        visits: (K,) expected steps with target k.
    """

    waypoints: np.ndarray
    p: np.ndarray
    visits: np.ndarray

    @property
    def bound(self) -> float:
        return float(min(1.0, self.visits @ self.p))


def step_probability(
    predictor: GPPredictor, waypoints: np.ndarray, calibrated: bool = True
) -> np.ndarray:
    """(K, D) reference waypoints -> (K,) the model's largest P(d < 0) on the nominal segment
    of the step that tracks each one (from the previous waypoint to it; the first: itself).

    A step's event is a collision anywhere on what it sweeps, and the validator certifies
    the whole edge, so this is the model's prediction for the step. Headings' differences
    wrap to [-pi, pi) (the shorter turn)."""
    w = np.asarray(waypoints, dtype=np.float64)
    delta = np.diff(w, axis=0, prepend=w[:1])
    if predictor.feature_map.name == "se2":
        delta[:, 2] = wrap_angle(torch.as_tensor(delta[:, 2])).numpy()
    t = np.linspace(-1.0, 0.0, STEP_POINTS)[:, None, None]
    points = (w + t * delta).reshape(-1, w.shape[-1])
    p = predictor.collision_probability(*predictor.predict_numpy(points), calibrated=calibrated)
    return p.reshape(STEP_POINTS, len(w)).max(0)


def expected_visits(robot: Robot, waypoints: np.ndarray, seed: int, rollouts: int) -> np.ndarray:
    """(K,) the mean number of steps the robot's tracker spends with waypoint k as its target,
    over `rollouts` noisy rollouts (no world; seeded)."""
    path = torch.as_tensor(waypoints)
    batch = path.expand(rollouts, *path.shape).contiguous()
    lengths = torch.full((rollouts,), len(path))
    rollout = robot.track(batch, lengths, torch.Generator().manual_seed(seed))
    index = rollout.target_index[rollout.active]
    return torch.bincount(index, minlength=len(path)).double().numpy() / rollouts


def waypoint_probability(
    predictor: GPPredictor,
    robot: Robot,
    states: np.ndarray,
    waypoint_spacing: float,
    step_model: str = "calibrated",
) -> tuple[np.ndarray, np.ndarray]:
    """The tracker's reference path (K, D) along the path `states` (M, D) and (K,) the
    model's P(the step towards waypoint k collides): "calibrated" (the conformal fraction,
    GPPredictor.collision_probability) or "gaussian" (the GP's own Phi(-E[d] / sqrt(V)))."""
    waypoints = robot.reference_path(np.asarray(states, dtype=np.float64), waypoint_spacing)
    calibrated = step_model != "gaussian"
    if predictor.label == "swept_noise":  # its event needs the nominal step's geometry
        return waypoints, step_probability(predictor, waypoints, calibrated)
    return waypoints, predictor.collision_probability(
        *predictor.predict_numpy(waypoints), calibrated
    )


def path_risk_bound(
    predictor: GPPredictor,
    robot: Robot,
    states: np.ndarray,
    waypoint_spacing: float,
    seed: int,
    rollouts: int = BOUND_ROLLOUTS,
    step_model: str = "calibrated",
) -> PathRiskBound:
    """Boole's bound on the probability that executing the path `states` (M, D) collides, for
    the tracker following it at `waypoint_spacing` (see the module docstring), with p_k from
    `waypoint_probability`'s `step_model`."""
    waypoints, p = waypoint_probability(predictor, robot, states, waypoint_spacing, step_model)
    return PathRiskBound(waypoints, p, expected_visits(robot, waypoints, seed, rollouts))


@dataclass(frozen=True)
class ObservedRisk:
    """What `trials` executions of a path show of its risk: `failures` (not reaching the goal
    collision-free), their rate, and its one-sided Clopper-Pearson `upper` bound at
    `confidence`. The one place an execution count becomes a risk (workflow, budget, report)."""

    failures: int
    trials: int
    confidence: float = 0.95

    @classmethod
    def of(cls, success: np.ndarray, confidence: float = 0.95) -> ObservedRisk:
        """(N,) per-execution success flags -> their observed risk."""
        return cls(len(success) - int(np.sum(success)), len(success), confidence)

    @property
    def rate(self) -> float:
        return self.failures / self.trials

    @property
    def bound(self) -> float:
        """`upper`, as the allocation reads a path's risk (PathRisk)."""
        return self.upper

    @property
    def upper(self) -> float:
        return clopper_pearson_upper(self.failures, self.trials, self.confidence)

    def exceeds(self, budget: float, level: float = 0.05) -> bool:
        """Whether the failures reject "failure <= budget" (exceeds_budget)."""
        return exceeds_budget(self.failures, self.trials, budget, level)


def observe_until(
    run: Callable[[int, int], np.ndarray],
    trials: int,
    looks: int,
    budget: float,
    confidence: float = 0.95,
) -> ObservedRisk:
    """Up to `trials` executions against `budget`, in `looks` equal batches (`run(count,
    look)` gives a batch's (count,) success flags): stop at the first look whose upper bound
    is within the budget, or once no later look could bring it there. Each look's bound is at
    confidence 1 - (1 - confidence) / looks (Bonferroni), so the verdict keeps `confidence`
    however early it comes; the result carries that per-look confidence."""
    per_look = 1 - (1 - confidence) / looks
    batch = math.ceil(trials / looks)
    success: list[np.ndarray] = []
    for look in range(looks):
        count = min(batch, trials - sum(map(len, success)))
        if count <= 0:
            break
        success.append(run(count, look))
        observed = ObservedRisk.of(np.concatenate(success), per_look)
        best_case = ObservedRisk(observed.failures, trials, per_look)
        if observed.upper <= budget or best_case.upper > budget:
            break
    return observed


def clopper_pearson_upper(failures: int, trials: int, confidence: float = 0.95) -> float:
    """The one-sided upper confidence bound of a failure probability from `failures` of
    `trials` independent executions: the p with P(Binomial(trials, p) <= failures) =
    1 - confidence (exact, conservative; 1 when every trial failed)."""
    if not 0 <= failures <= trials or trials < 1:
        raise ValueError(f"need 0 <= failures <= trials and trials >= 1, got {failures}/{trials}")
    if failures == trials:
        return 1.0
    return float(beta.ppf(confidence, failures + 1, trials - failures))


def exceeds_budget(failures: int, trials: int, budget: float, level: float = 0.05) -> bool:
    """The one-sided binomial test of "failure <= budget": rejected when
    P(Binomial(trials, budget) >= failures) < level."""
    return bool(binom.sf(failures - 1, trials, budget) < level)
