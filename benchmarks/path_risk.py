"""Path-risk estimators against executions: sound, tight, and what each costs.

    make demo                            # once: runs/demo's model and plan config
    python benchmarks/path_risk.py [--pairs 20] [--deltas 0.01 0.05 0.1] [--trials 1000]
    python benchmarks/path_risk.py --config configs/plan/dubins_rrt.yaml \
        --model runs/dubins_risk/model --time 5      # any plan config and its checkpoint
    python benchmarks/path_risk.py --rows runs/mbm_risk   # the rows of a finished benchmark
    python benchmarks/path_risk.py --rows runs/arm7_paths # or every `ccgp plan` folder there

CCGP-MP (the config's planner and validator) between `--pairs` seeded random start/goal pairs
of the config's world at each per-state δ; each solved path executed `--trials` times
(execute_path, the plan's execution seed: the observed failure). Every estimator the budget
can plan to (`risk_model`) estimates each path's risk with the plan's bound seed:
  - Boole (calibrated), Boole (Gaussian): risk.path_risk_bound, sum_k E[n_k] p_k;
  - Monte Carlo: monte_carlo.monte_carlo_risk, 1000 executions' 95 % upper bound.
Per estimator, the issue's criteria: sound = the observed failures do not reject "failure <=
estimate" at 5 % (one-sided binomial), over every solved path; tight = the median estimate /
observed over paths failing in >= 2 % of executions, and the share of paths with no failure
whose estimate is <= 1 %; cost = the median time of one estimate (the first path's excluded:
compilation). The second table splits Boole's slack on paths with >= `--min-failures`
failures: the per-step factor (the bound over the executions' mean number of colliding steps)
and the double count (that mean over the observed failure). With `--rows DIR`, the criteria
of the estimate every rows.json under DIR recorded (`risk_bound`, by the run's risk_model,
against its executions, the rows executed `--trials` times; benchmarks/mbm.py writes them),
every `ccgp plan` folder (path.json, metrics.json: per planner and per-state delta) and every
`ccgp evaluate` results.json (per setup, planner and delta or budget), per family and planner.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from common import markdown_table

from ccgp_torch.config import PlanConfig, load_config
from ccgp_torch.errors import CcgpError
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.monte_carlo import monte_carlo_risk
from ccgp_torch.planning.risk import exceeds_budget, path_risk_bound
from ccgp_torch.planning.workflow import plan_once
from ccgp_torch.robots import make_robot
from ccgp_torch.seeds import bound_seed, execution_seed
from ccgp_torch.worlds import load_world


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--config", type=Path, default=Path("runs/demo/plan/config.yaml"))
    parser.add_argument("--model", type=Path, default=Path("runs/demo/model"))
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--deltas", type=float, nargs="+", default=[0.01, 0.05, 0.1])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--time", type=float, default=None, help="planner seconds a plan")
    parser.add_argument("--min-failures", type=int, default=5)
    parser.add_argument("--rows", type=Path, help="report a finished run's rows.json files")
    args = parser.parse_args()
    if args.rows:
        return _report_rows(args.rows, args.trials)
    began = time.perf_counter()
    base = load_config(PlanConfig, args.config)
    if args.time is not None:
        base = base.model_copy(update={"time": args.time})
    world, robot = load_world(base.world), make_robot(base.robot)
    predictor = load_predictor(args.model, base, world, robot)
    low, high = robot.state_bounds(world).T
    if robot.state_dim > len(low):  # the car's heading
        low, high = np.append(low, -np.pi), np.append(high, np.pi)
    rng = np.random.default_rng(0)
    pairs = [(rng.uniform(low, high), rng.uniform(low, high)) for _ in range(args.pairs)]
    spacing = base.waypoint_spacing

    def boole(model: str) -> Callable[[np.ndarray, int], float]:
        def estimate(states: np.ndarray, seed: int) -> float:
            risk = path_risk_bound(predictor, robot, states, spacing, seed, step_model=model)
            return float(risk.visits @ risk.p)  # unclipped

        return estimate

    estimators = {
        "Boole (calibrated)": boole("calibrated"),
        "Boole (Gaussian)": boole("gaussian"),
        "Monte Carlo": lambda states, seed: (
            monte_carlo_risk(robot, world, states, spacing, seed).bound
        ),
    }
    paths = []  # per path: observed failures, mean colliding steps, estimates, their times
    for delta in args.deltas:
        for index, (start, goal) in enumerate(pairs):
            update = {"start": tuple(start), "goal": tuple(goal), "delta": delta, "seed": index}
            config = base.model_copy(update=update)
            try:
                result, _ = plan_once(config, predictor, world, robot)
            except CcgpError:  # a start or goal that fails the constraint
                continue
            if not result.solved:
                continue
            seed = execution_seed(config.seed)
            trials = execute_path(robot, world, result.states, args.trials, seed, spacing)
            path = {
                "delta": delta,
                "failures": int((~trials.success).sum()),
                "steps": trials.hits.sum() / args.trials,
            }
            for name, estimate in estimators.items():
                t0 = time.perf_counter()
                path[name] = estimate(result.states, bound_seed(config.seed))
                path[name + " ms"] = 1e3 * (time.perf_counter() - t0)
            paths.append(path)
    print(
        markdown_table(
            criteria := _criteria(paths, list(estimators), args.trials), list(criteria[0])
        )
    )
    print()
    print(
        markdown_table(
            slack := _slack(paths, args.deltas, args.trials, args.min_failures), list(slack[0])
        )
    )
    print(f"wall time {time.perf_counter() - began:.0f} s")


def _report_rows(root: Path, trials: int) -> None:
    """The criteria of the recorded estimates of the paths executed `trials` times, per family
    and planner, and over all."""
    rows = [r for f in sorted(root.rglob("rows.json")) for r in json.loads(f.read_text())]
    rows += [_plan_row(f.parent) for f in sorted(root.rglob("path.json"))]
    for f in sorted(root.rglob("results.json")):  # ccgp evaluate's rows
        for r in json.loads(f.read_text()):
            level = f", Δ = {r['risk']:g}" if r.get("risk") else ""
            level += f", δ = {r['delta']:g}" if r.get("delta") and not level else ""
            rows.append(r | {"family": r["setup"], "planner": r["planner"] + level})
    rows = [r for r in rows if r.get("solved") and "risk_bound" in r and r["trials"] == trials]
    groups: dict[str, list[dict]] = {}
    distinct: dict[str, dict] = {}  # one row a path: plans that returned the same path agree
    for r in rows:
        path = {"failures": r["trials"] - r["successes"], "estimate": r["risk_bound"]}
        for key in (f"{r['family']}, {r['planner']}", f"all, {r['planner']}", "all"):
            groups.setdefault(key, []).append(path)
        distinct.setdefault(json.dumps(np.round(r["states"], 6).tolist()), path)
    groups["all, distinct paths"] = list(distinct.values())
    print(f"{len(rows)} paths, {len(distinct)} distinct")
    table = []
    for key, paths in sorted(groups.items(), key=lambda item: item[0].startswith("all")):
        row = _criteria(paths, ["estimate"], trials)[0]
        table.append({"group": key} | {k: v for k, v in row.items() if "ms" not in k})
    print(markdown_table(table, list(table[0])))


def _plan_row(run: Path) -> dict:
    """A `ccgp plan` run's folder as a row: its path record and executions, the family its
    per-state delta."""
    path, metrics = (json.loads((run / name).read_text()) for name in ("path.json", "metrics.json"))
    executions = metrics.get("execution") or {"trials": 0, "successes": 0}
    family = f"delta {path['delta']:g}"
    return path | executions | {"family": family, "planner": path["planner"]}


def _criteria(paths: list[dict], names: list[str], trials: int) -> list[dict]:
    """The issue's three criteria and the cost, per estimator over all paths."""
    rows = []
    failing = [p for p in paths if p["failures"] >= 0.02 * trials]
    clean = [p for p in paths if p["failures"] == 0]
    for name in names:
        sound = [not exceeds_budget(p["failures"], trials, min(p[name], 1.0)) for p in paths]
        ratios = [p[name] / (p["failures"] / trials) for p in failing]
        rows.append(
            {
                "estimator": name,
                "paths": len(paths),
                "sound": f"{100 * np.mean(sound):.1f} %",
                "paths failing ≥ 2 %": len(failing),
                "median estimate / observed": float(np.median(ratios)) if ratios else "",
                "paths with no failure": len(clean),
                "of those, estimate ≤ 1 %": (
                    f"{100 * np.mean([p[name] <= 0.01 for p in clean]):.0f} %" if clean else ""
                ),
                "median ms an estimate": (
                    float(np.median([p[name + " ms"] for p in paths[1:]]))
                    if name + " ms" in paths[0]
                    else ""
                ),
            }
        )
    return rows


def _slack(paths: list[dict], deltas: list[float], trials: int, min_failures: int) -> list[dict]:
    """Boole's slack split into the per-step factor and the double count, per delta."""
    rows = []
    for delta in deltas:
        solved = [p for p in paths if p["delta"] == delta]
        failed = [p for p in solved if p["failures"] >= min_failures]
        row: dict = {"δ": delta, "paths solved": len(solved), "failed ≥ 5": len(failed)}
        for model in ("calibrated", "Gaussian"):
            name = f"Boole ({model})"
            row[f"per-step factor ({model})"] = _median([p[name] / p["steps"] for p in failed])
        observed = [p["steps"] / (p["failures"] / trials) for p in failed]
        row["colliding steps a failed execution"] = _median(observed)
        rows.append(row)
    return rows


def _median(values: list[float]) -> float | str:
    return float(np.median(values)) if values else ""


if __name__ == "__main__":
    main()
