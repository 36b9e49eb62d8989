"""OMPL benchmark logs of an experiment, parsed back with the parser OMPL ships
(ompl._benchmark_statistics.readBenchmarkLog, what ompl_benchmark_statistics.py runs)."""

from __future__ import annotations

import json
import sqlite3

import pytest

from ccgp_torch.ompl_log import write_ompl_logs
from tests.helpers import write_yaml

ROWS = [
    {"setup": "a", "pair": 0, "planner": "CCGP-MP", "delta": 0.05, "solved": True,
     "approximate": False, "planning_time_s": 0.25, "length": 9.5, "edges": 40,
     "success_rate": 0.97, "risk_bound": 0.06, "min_g": 1.9},
    {"setup": "a", "pair": 1, "planner": "CCGP-MP", "delta": 0.05, "solved": False,
     "error": "field 'start': fails the chance constraint"},
    {"setup": "a", "pair": 0, "planner": "B", "delta": None, "risk": 0.1, "solved": True,
     "approximate": False, "planning_time_s": 1.5, "length": 8.0, "edges": 90,
     "success_rate": 0.95, "risk_bound": 0.09, "min_g": 1.2},
    {"setup": "b", "pair": 0, "planner": "LQG-MP", "delta": None, "solved": True,
     "approximate": False, "planning_time_s": 0.03, "length": 10.0, "success_rate": 1.0,
     "risk_bound": 0.01, "min_g": 2.5},
]  # fmt: skip


def test_logs_parse_back_with_ompls_parser(tmp_path):
    ompl_stats = pytest.importorskip("ompl._benchmark_statistics")
    (tmp_path / "results.json").write_text(json.dumps(ROWS))
    write_yaml(
        tmp_path / "config.yaml",
        {"seed": 7, "world": "w.yaml", "collect": "c.yaml", "train": "t.yaml",
         "planners": [{"name": "CCGP-MP"}]},
    )  # fmt: skip
    logs = write_ompl_logs(tmp_path)
    assert [p.name for p in logs] == ["a.log", "b.log"]
    db = tmp_path / "benchmark.db"
    ompl_stats.readBenchmarkLog(str(db), [str(p) for p in logs], False)
    con = sqlite3.connect(db)
    experiments = con.execute("SELECT name, seed, runcount FROM experiments").fetchall()
    assert experiments == [("a", "7", 2), ("b", "7", 1)]
    runs = con.execute(
        "SELECT plannerConfigs.name, time, solved, approximate_solution, solution_length, "
        "graph_motions, execution_success, risk_bound, min_g FROM runs JOIN plannerConfigs "
        "ON runs.plannerid = plannerConfigs.id ORDER BY runs.id"
    ).fetchall()
    assert runs == [
        ("CCGP-MP (δ = 0.05)", 0.25, 1, 0, 9.5, 40, 0.97, 0.06, 1.9),
        ("CCGP-MP (δ = 0.05)", None, 0, 0, None, None, None, None, None),
        ("B (Δ = 0.1)", 1.5, 1, 0, 8.0, 90, 0.95, 0.09, 1.2),
        ("LQG-MP", 0.03, 1, 0, 10.0, None, 1.0, 0.01, 2.5),
    ]
