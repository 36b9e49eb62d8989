"""What every table of an experiment's report shares: rows grouped by (setup, planner,
level), their order, and how a number or a level is written in a cell."""

from __future__ import annotations

from collections import defaultdict
from typing import TypedDict

import numpy as np

from ccgp_torch.planning.records import Level, LevelKind, SweepRow, row_level


class LevelFields(TypedDict):
    """A line's level: its delta, or its budget's risk (the other None)."""

    delta: float | None
    risk: float | None


class Line(LevelFields):
    """What every line of a report's tables has: its setup, planner and level."""

    setup: str
    planner: str


class SummaryLine(Line):
    """A line of the main table (the paper's Table I): solved fraction, success, length, times."""

    pairs: int
    solved: float
    median_success: float
    mean_success: float
    median_length: float
    median_planning_time_s: float
    median_edge_time_ms: float


class CalibrationLine(Line):
    """A line of the calibration table: the worst state's predicted and observed P(d < 0)
    against the path's failure, and the ECE (with its resampled interval)."""

    paths: int
    median_worst_predicted: float
    median_worst_observed: float
    mean_path_failure: float
    ece: float
    ece_interval: list[float]
    ece_waypoint: float


class ReliabilityBin(TypedDict):
    low: float
    high: float
    visits: int
    predicted: float
    observed: float


class Reliability(TypedDict):
    """A reliability diagram: its bins, the ECE and the visits it pools."""

    bins: list[ReliabilityBin]
    ece: float
    visits: int


Groups = dict[tuple[str, str, Level | None], list[SweepRow]]


def median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


def cell(value: float | None, spec: str, scale: float = 1.0, unit: str = "") -> str:
    """A table cell: the number in `spec`, or a dash where there is none (NaN, or null read
    back from summary.json)."""
    if value is None or not np.isfinite(value):
        return "—"
    return f"{scale * value:{spec}}{unit}"


def groups(rows: list[SweepRow]) -> Groups:
    """Rows by (setup, planner, level): the level is the delta, or a budgeted planner's risk."""
    grouped: Groups = defaultdict(list)
    for row in rows:
        grouped[(row.get("setup", "main"), row["planner"], row_level(row))].append(row)
    return grouped


def sort_key(line: Line) -> tuple[str, bool, tuple[bool, float], str]:
    level = (line.get("risk") is not None, line.get("risk") or line["delta"] or 0.0)
    return (
        line["setup"],
        line["delta"] is not None or line.get("risk") is not None,
        level,
        line["planner"],
    )


def level_fields(level: Level | None) -> LevelFields:
    return {
        "delta": level.value if level and level.kind is LevelKind.DELTA else None,
        "risk": level.value if level and level.kind is LevelKind.RISK else None,
    }


def level_text(line: Line) -> str:
    if line.get("risk") is not None:
        return f"Δ = {line['risk']:g}"
    return "—" if line["delta"] is None else f"{line['delta']:g}"
