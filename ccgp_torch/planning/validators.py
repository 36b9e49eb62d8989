"""State and edge validators for the chance constraint g(x) >= c(delta).

One interface for every validator: `check_state(x)`, `check_edge(a, b)` for straight edges,
`check_curve(interpolate, length)` for curved ones (Dubins curves give an interpolation
function), and `check_edges(a, b)` for a batch. Each counts the edges it decided and the
g-evaluations it spent; planners read the counters into metrics.json.

- `ShgoValidator`: the paper's method, min of g over t in [0, 1] by scipy's SHGO.
- `DenseValidator`: g at a fixed spacing along the edge in one batch; fast, but only as good
  as its spacing (a dip narrower than the spacing is missed).
- `CertifiedValidator` (planning/certified.py): accepts only with a proof that g >= c on the
  whole edge.
- `GeometricValidator`: the baselines' plain collision check (no uncertainty).

States and edges are float64 numpy arrays: validators sit at the OMPL boundary, where each call
holds a handful of points and numpy's per-op cost (~1 us) beats torch's (~5 us). The GP itself
runs in numpy on the CPU and in torch on CUDA (`_predict`).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import torch
from scipy.optimize import shgo

from ccgp_torch.config import (
    DenseValidatorConfig,
    ShgoValidatorConfig,
    ValidatorConfig,
    default,
)
from ccgp_torch.gp.predictor import GPPredictor
from ccgp_torch.worlds import Scene, World

if TYPE_CHECKING:
    from ccgp_torch.robots import Robot

NUMPY_MAX_TRAIN = 512  # above this many training points the GP runs in torch (see _predict)

Interpolation = Callable[[np.ndarray], np.ndarray]  # (m,) t in [0, 1] -> (m, D) states


@dataclass
class ValidatorStats:
    """Counters of one validator's work."""

    states: int = 0
    edges: int = 0
    valid_edges: int = 0
    evaluations: int = 0
    undecided: int = 0  # edges rejected because a cap on evaluations was reached
    exact_variances: int = 0  # certified points the variance bound left to the exact variance
    edge_time_s: float = 0.0  # wall time spent deciding edges and curves

    def as_dict(self) -> dict[str, float]:
        return dict(vars(self))

    @property
    def edge_time_ms(self) -> float:
        """Mean wall time per edge, milliseconds (the paper's Table I "edge evaluation")."""
        return 1e3 * self.edge_time_s / max(self.edges, 1)


def straight(a: np.ndarray, b: np.ndarray) -> Interpolation:
    """The straight edge from a (D,) to b (D,)."""
    return lambda t: a + t[:, None] * (b - a)


class Validator(ABC):
    """What a planner asks: is a state valid, is a whole edge or curve valid. Counts its work.

    Attributes:
        constraint: the constraint in words, for error messages (with the fix for a failure).
    """

    name: ClassVar[str]  # the `kind` of its ValidatorConfig (VALIDATORS)
    constraint = "the validity check"

    def __init__(self) -> None:
        self.stats = ValidatorStats()

    @classmethod
    @abstractmethod
    def from_config(
        cls,
        config: ValidatorConfig,
        predictor: GPPredictor,
        delta: float,
        world: World | Scene,
        robot: Robot,
    ) -> Validator:
        """The validator a plan config's `validator:` names, with its settings."""

    def check_state(self, x: np.ndarray) -> bool:
        """(D,) state -> whether it is valid."""
        self.stats.states += 1
        return self._state_ok(np.asarray(x, dtype=np.float64))

    def describe(self, x: np.ndarray) -> str:
        """What the check sees at the (D,) state x, for messages: '' when it has nothing."""
        return ""

    def check_edge(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the whole straight edge from a (D,) to b (D,) is valid."""
        return bool(self.check_edges(np.asarray(a)[None], np.asarray(b)[None])[0])

    def check_curve(
        self, interpolate: Interpolation, length: float, turn_rate: float | None = None
    ) -> bool:
        """Whether the whole curve t -> interpolate(t), t in [0, 1], is valid.

        `length` bounds the curve's arc length from above, and the curve must move at constant
        speed in t (the certified validator's proof relies on both). Without `turn_rate` the
        length is of the whole state; with it (states (x, y, theta)) the length is of the
        planar path and |d theta / d arc length| <= turn_rate (a Dubins curve: 1 / rho).
        """
        t0 = time.perf_counter()
        valid = self._decide(interpolate, length, turn_rate)
        self._count(1, int(valid), t0)
        return valid

    def check_edges(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(E, D), (E, D) -> (E,) bool: whether each whole straight edge is valid."""
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        t0 = time.perf_counter()
        valid = self._decide_edges(a, b)
        self._count(len(valid), int(valid.sum()), t0)
        return valid

    def _count(self, edges: int, valid: int, t0: float) -> None:
        self.stats.edges += edges
        self.stats.valid_edges += valid
        self.stats.edge_time_s += time.perf_counter() - t0

    def _decide_edges(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The decisions for a batch of straight edges: one curve at a time unless batched."""
        return np.array(
            [
                self._decide(straight(ai, bi), float(np.linalg.norm(bi - ai)))
                for ai, bi in zip(a, b, strict=True)
            ],
            dtype=bool,
        )

    @abstractmethod
    def _state_ok(self, x: np.ndarray) -> bool:
        """The validator's own decision for one (D,) state."""

    @abstractmethod
    def _decide(
        self, interpolate: Interpolation, length: float, turn_rate: float | None = None
    ) -> bool:
        """The validator's own decision for one curve."""


class GeometricValidator(Validator):
    """The baselines' plain collision check: the robot never touches an obstacle (d >= 0).

    Straight edges use the robot's `swept_clearance` (exact for the planar robots). A curve is
    sampled at `spacing` of arc length and accepted when every sample has d >= spacing / 2,
    which is a proof because a planar robot's signed distance is 1-Lipschitz in its position.
    """

    name = "geometric"
    constraint = "the collision check d >= 0 (it is inside an obstacle; move it)"

    def __init__(self, world: World | Scene, robot: Robot, spacing: float = 0.01) -> None:
        super().__init__()
        self.world = world
        self.robot = robot
        self.spacing = spacing

    @classmethod
    def from_config(
        cls,
        config: ValidatorConfig,
        predictor: GPPredictor,
        delta: float,
        world: World | Scene,
        robot: Robot,
    ) -> Validator:
        return cls(world, robot)

    def _distance(self, x: np.ndarray) -> np.ndarray:
        self.stats.evaluations += len(x)
        return self.robot.clearance(self.world, torch.as_tensor(x)).numpy()

    def _state_ok(self, x: np.ndarray) -> bool:
        return bool(self._distance(x[None])[0] >= 0)

    def describe(self, x: np.ndarray) -> str:
        return f"d = {self._distance(np.asarray(x, dtype=np.float64)[None])[0]:.3g}"

    def _decide(
        self, interpolate: Interpolation, length: float, turn_rate: float | None = None
    ) -> bool:
        count = max(2, math.ceil(length / self.spacing) + 1)
        return bool(self._distance(interpolate(np.linspace(0, 1, count))).min() >= self.spacing / 2)

    def _decide_edges(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        self.stats.evaluations += len(a)
        d = self.robot.swept_clearance(self.world, torch.as_tensor(a), torch.as_tensor(b))
        return d.numpy() >= 0


class EdgeValidator(Validator):
    """Decides states and edges against g(x) = E[d] / sqrt(2 V[d]) >= c(delta).

    Args:
        predictor: the frozen GP posterior of d.
        delta: the allowed collision probability per state, 0 < delta < 0.5.
    """

    def __init__(self, predictor: GPPredictor, delta: float) -> None:
        super().__init__()
        self.predictor = predictor
        self.delta = delta
        self.c = predictor.threshold(delta)  # erfinv(1 - 2 delta), or the conformal quantile
        self.constraint = (
            f"the chance constraint P(d < 0) <= {delta} (it is in or too near an obstacle; "
            "move it or raise delta)"
        )
        self.device = predictor.alpha.device
        self.use_numpy = self.device.type == "cpu" and len(predictor.alpha) <= NUMPY_MAX_TRAIN

    @classmethod
    def from_config(
        cls,
        config: ValidatorConfig,
        predictor: GPPredictor,
        delta: float,
        world: World | Scene,
        robot: Robot,
    ) -> Validator:
        return cls(predictor, delta, **config.model_dump(exclude={"kind"}))

    def _predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(m, D) -> mean (m,), variance (m,); counts the evaluations.

        Small models run in numpy, where per-op overhead dominates and numpy's is lower; large
        ones in torch, whose BLAS is faster on the (m, n) x (n, n) product that dominates there.
        """
        self.stats.evaluations += len(x)
        if self.use_numpy:
            return self.predictor.predict_numpy(x)
        states = torch.as_tensor(x, dtype=self.predictor.alpha.dtype, device=self.device)
        mean, var = self.predictor.predict(states)
        return mean.cpu().numpy(), var.cpu().numpy()

    def g(self, x: np.ndarray) -> np.ndarray:
        """(m, D) states -> (m,) g = E[d] / sqrt(2 V[d])."""
        mean, var = self._predict(np.asarray(x, dtype=np.float64).reshape(-1, x.shape[-1]))
        return mean / np.sqrt(2.0 * var)

    def _state_ok(self, x: np.ndarray) -> bool:
        return bool(self.g(x[None])[0] >= self.c)

    def describe(self, x: np.ndarray) -> str:
        """E[d] and sqrt(V[d]) at x against what the constraint needs, E[d] >= q sqrt(V[d])
        (q = sqrt(2) c: the Gaussian or the conformal quantile)."""
        mean, var = self._predict(np.asarray(x, dtype=np.float64)[None])
        sd, q = float(np.sqrt(var[0])), math.sqrt(2.0) * self.c
        return f"E[d] = {mean[0]:.3g}, sd {sd:.3g}; it needs E[d] >= {q:.3g} sd = {q * sd:.3g}"


class DenseValidator(EdgeValidator):
    """g at points no more than `spacing` apart along the edge (both ends included)."""

    name = "dense"

    def __init__(
        self,
        predictor: GPPredictor,
        delta: float,
        spacing: float = default(DenseValidatorConfig, "spacing"),
    ) -> None:
        super().__init__(predictor, delta)
        self.spacing = spacing

    def _decide(
        self, interpolate: Interpolation, length: float, turn_rate: float | None = None
    ) -> bool:
        count = max(2, math.ceil(length / self.spacing) + 1)
        return bool(self.g(interpolate(np.linspace(0.0, 1.0, count))).min() >= self.c)


class ShgoValidator(EdgeValidator):
    """The paper's edge check: min over t in [0, 1] of g(x(t)) by scipy.optimize.shgo.

    Valid iff SHGO reports success and its minimum exceeds c. One g-evaluation per objective
    call, as in the paper's code (this is the baseline, so it is kept faithful, not fast). The
    defaults are the paper's call (rrt_motion_val.py): shgo(G, bounds=[(0, 1)], iters=10), with
    SciPy's default sampling (simplicial) and n; n=10 with Sobol sampling is a heavier search.
    """

    name = "shgo"

    def __init__(
        self,
        predictor: GPPredictor,
        delta: float,
        n: int | None = default(ShgoValidatorConfig, "n"),
        iters: int = default(ShgoValidatorConfig, "iters"),
        sampling_method: str = default(ShgoValidatorConfig, "sampling_method"),
    ) -> None:
        super().__init__(predictor, delta)
        self.options = {"iters": iters, "sampling_method": sampling_method}
        if n is not None:
            self.options["n"] = n

    def _decide(
        self, interpolate: Interpolation, length: float, turn_rate: float | None = None
    ) -> bool:
        def objective(t: np.ndarray) -> float:
            return float(self.g(interpolate(np.reshape(t, 1)))[0])

        result = shgo(objective, [(0.0, 1.0)], **self.options)
        return bool(result.success and result.fun > self.c)
