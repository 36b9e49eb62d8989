"""An experiment's rows as OMPL benchmark logs (ompl_benchmark_statistics.py, Planner Arena).

One log per setup (an OMPL "experiment": one problem family); one planner configuration per
(planner, level), e.g. `CCGP-MP (delta 0.05)`; one run per start/goal pair. The run properties
are OMPL's own where they exist (`time`, `solved`, `approximate solution`, `solution length`,
`graph motions`: the edges checked) and ours beside them (`execution success`, `risk bound`,
`min g`). The syntax is the EBNF of OMPL's benchmark documentation ("The benchmark logfile
format"); tests/test_ompl_log.py parses a log back with the parser OMPL ships.
"""

from __future__ import annotations

import socket
from collections import defaultdict
from datetime import datetime
from pathlib import Path

from ccgp_torch.config import ExperimentConfig, load_config
from ccgp_torch.files import atomic_write_text
from ccgp_torch.planning.records import SweepRow, row_level
from ccgp_torch.report import read_rows

# (property name and type as OMPL writes them, the row's key)
PROPERTIES = (
    ("time REAL", "planning_time_s"),
    ("solved BOOLEAN", "solved"),
    ("approximate solution BOOLEAN", "approximate"),
    ("solution length REAL", "length"),
    ("graph motions INTEGER", "edges"),
    ("execution success REAL", "success_rate"),
    ("risk bound REAL", "risk_bound"),
    ("min g REAL", "min_g"),
)


def _value(row: SweepRow, key: str) -> str:
    value = row.get(key)
    if key == "approximate" and value is None:  # a row with an error planned nothing
        value = False
    if value is None:
        return ""  # OMPL's parser stores an empty field as NULL
    if isinstance(value, bool):
        return str(int(value))
    return repr(float(value)) if isinstance(value, float) else str(value)


def ompl_log(rows: list[SweepRow], setup: str, seed: int, date: str) -> str:
    """The OMPL benchmark log of one setup's rows."""
    mine = [r for r in rows if r.get("setup", "main") == setup]
    planners: dict[str, list[SweepRow]] = defaultdict(list)
    for row in mine:
        level = row_level(row)
        name = row["planner"] + ("" if level is None else f" ({level})")
        planners[name].append(row)
    runs = max((len(v) for v in planners.values()), default=0)
    time_limit = max((r.get("planning_time_s") or 0.0 for r in mine), default=0.0)
    lines = [
        "ccgp_torch version 0",
        f"Experiment {setup}",
        f"Running on {socket.gethostname()}",
        f"Starting at {date}",
        "<<<|",
        f"ccgp_torch experiment, setup {setup}: one run per start/goal pair",
        "|>>>",
        f"{seed} is the random seed",
        f"{time_limit!r} seconds per run",
        "0 MB per run",
        f"{runs} runs per planner",
        f"{sum(r.get('planning_time_s') or 0.0 for r in mine)!r} seconds spent to collect the data",
        f"{len(planners)} planners",
    ]
    for name, group in planners.items():
        lines += [name, "0 common properties", f"{len(PROPERTIES)} properties for each run"]
        lines += [prop for prop, _ in PROPERTIES]
        lines.append(f"{len(group)} runs")
        for row in sorted(group, key=lambda r: r["pair"]):
            lines.append("".join(f"{_value(row, key)}; " for _, key in PROPERTIES))
        lines.append(".")
    return "\n".join(lines) + "\n"


def write_ompl_logs(directory: Path) -> list[Path]:
    """DIR/ompl/<setup>.log for every setup of an experiment's DIR/results.json (its seed from
    DIR/config.yaml, its date the results' modification time); their paths."""
    results = directory / "results.json"
    rows = read_rows(results)
    seed = load_config(ExperimentConfig, directory / "config.yaml").seed
    date = datetime.fromtimestamp(results.stat().st_mtime).strftime("%Y-%m-%d %H:%M:%S")
    written = []
    for setup in dict.fromkeys(r.get("setup", "main") for r in rows):
        path = directory / "ompl" / f"{setup}.log"
        atomic_write_text(path, ompl_log(rows, setup, seed, date))
        written.append(path)
    return written
