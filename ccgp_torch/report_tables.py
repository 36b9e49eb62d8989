"""What every table of an experiment's report shares: rows grouped by (setup, planner,
level), their order, and how a number or a level is written in a cell."""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from ccgp_torch.viz.report_figures import row_level


def median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


def cell(value: float | None, spec: str, scale: float = 1.0, unit: str = "") -> str:
    """A table cell: the number in `spec`, or a dash where there is none (NaN, or null read
    back from summary.json)."""
    if value is None or not np.isfinite(value):
        return "—"
    return f"{scale * value:{spec}}{unit}"


def groups(rows: list[dict[str, Any]]) -> dict[tuple, list[dict[str, Any]]]:
    """Rows by (setup, planner, level): the level is the delta, or a budgeted planner's risk."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[(row.get("setup", "main"), row["planner"], row_level(row))].append(row)
    return groups


def sort_key(line: dict[str, Any]) -> tuple:
    level = (line.get("risk") is not None, line.get("risk") or line["delta"] or 0.0)
    return (
        line["setup"],
        line["delta"] is not None or line.get("risk") is not None,
        level,
        line["planner"],
    )


def level_fields(level: tuple[str, float] | None) -> dict[str, float | None]:
    return {
        "delta": level[1] if level and level[0] == "δ" else None,
        "risk": level[1] if level and level[0] == "Δ" else None,
    }


def level_text(line: dict[str, Any]) -> str:
    if line.get("risk") is not None:
        return f"Δ = {line['risk']:g}"
    return "—" if line["delta"] is None else f"{line['delta']:g}"
