"""The JSON records that plans leave, typed: path.json (`PathRecord`) and the rows of a sweep
(`SweepRow`: one cell of (setup, pair, planner, level); results.json holds them and `ccgp
report` reads them back). TypedDicts, since they go to and come from JSON as they are; a key
that only some records carry (a budget's `risk`, the executions' `trials`) is optional."""

from __future__ import annotations

from enum import Enum
from typing import NamedTuple, TypedDict


class AllocationRecord(TypedDict):
    """One round of a path budget's risk allocation (budget.AllocationRound)."""

    delta: float
    solved: bool
    length: float | None
    risk_bound: float | None
    planning_time_s: float


class VerificationRecord(TypedDict):
    """One verification by execution (budget.Verification)."""

    delta: float
    trials: int
    failures: int
    risk_mc: float
    risk_mc_upper: float
    confidence: float
    passed: bool
    by_estimate: bool


class RiskRecord(TypedDict, total=False):
    """What is known of a path's risk, each only where it applies: the budget, the model's
    bound, the executions' failure rate and its Clopper-Pearson bound, the budget's rounds."""

    risk: float | None
    risk_bound: float
    risk_mc: float
    risk_mc_upper: float
    allocation: list[AllocationRecord]
    verification: list[VerificationRecord]


class RobotDifference(TypedDict):
    """A setting of the executing robot that differs from the model's (other_robot: warn)."""

    field: str
    trained: object
    planned: object


class PathRecord(RiskRecord, total=False):
    """path.json: the path and what the model says of it."""

    states: list[list[float]]
    solved: bool
    approximate: bool
    delta: float | None
    threshold_c: float
    quantile: str
    planner: str
    validator: str
    min_g: float | None
    planning_time_s: float
    length: float
    robot_differences: list[RobotDifference]


class CalibrationRecord(TypedDict):
    """A path's per-waypoint calibration: the model's P(d < 0) at the waypoint and along the
    step to it, and the executions' steps (visits) and collisions (hits) there."""

    predicted: list[float]
    predicted_step: list[float]
    visits: list[int]
    hits: list[int]


class ExecutionSummary(TypedDict, total=False):
    """A path's executions in brief (execution.TrialResults.summary)."""

    trials: int
    successes: int
    collisions: int
    success_rate: float
    collision_rate: float
    reached_rate: float
    median_min_distance: float
    median_steps: float


class SweepRow(RiskRecord, ExecutionSummary, total=False):
    """One cell of a sweep: its setup, pair and planner at a level (delta, or a budget's
    risk), what planning gave (or the error), and the executions' summary."""

    setup: str
    pair: int
    planner: str
    delta: float | None
    start: list[float]
    goal: list[float]
    solved: bool
    error: str
    length: float
    planning_time_s: float
    states: list[list[float]]
    min_g: float | None
    allocated_delta: float
    edges: int
    edge_time_ms: float
    min_distances: list[float]
    calibration: CalibrationRecord


class LevelKind(str, Enum):
    """What a sweep's level is: a per-state probability δ, or a budget Δ for the whole path."""

    DELTA = "δ"
    RISK = "Δ"


class Level(NamedTuple):
    """A sweep's level: its kind and its value."""

    kind: LevelKind
    value: float

    def __str__(self) -> str:
        return f"{self.kind.value} = {self.value:g}"


def row_level(row: SweepRow) -> Level | None:
    """A row's level: (δ, delta) for a per-state planner, (Δ, risk) for a budgeted one, None for
    a planner that uses neither (it belongs to every level)."""
    risk = row.get("risk")
    if risk is not None:
        return Level(LevelKind.RISK, risk)
    delta = row.get("delta")
    return None if delta is None else Level(LevelKind.DELTA, delta)
