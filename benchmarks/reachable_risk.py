"""Which pairs have a path within a budget at all: a known-map search where a budget failed.

    ccgp evaluate configs/experiments/linear_risk_mc.yaml --out runs/lr_rounds ...   # first
    python benchmarks/reachable_risk.py runs/lr_rounds [--planner "risk r4"] [--risk 0.01]
        [--margins 0.5 0.55 ... 1.3] [--seeds 2] [--edges 2000] [--trials 2000] [--check 4000]
        [--workers 2]

For each start/goal pair that `--planner` (a budgeted planner of the `ccgp evaluate` folder)
left unsolved: RRT* with the plain collision check (`--edges` edge checks, plan seeds
0..`--seeds`-1; an edge budget gives the same paths on any machine, a time budget does not) in the
run's world with the robot's disc grown by each `--margin` (a path at least that far from every
obstacle; its start and goal must be), each path's failure observed in `--trials` executions in
the true world (monte_carlo.execution_success, seed 0), and the least of them checked by
`--check` fresh executions (seed 1). A pair has a path within the budget when the check
observes at most `--risk`; none that this search finds when the check rejects "failure <=
risk" at 5 % (one-sided binomial). Not a proof that no path exists: the paths a margin sweep of
shortest paths finds, which keep their clearance where the world is narrow and follow the
grown obstacles elsewhere.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
from common import markdown_table

from ccgp_torch.config import load_config
from ccgp_torch.config.experiments import ExperimentConfig
from ccgp_torch.parallel import map_tasks
from ccgp_torch.planning.monte_carlo import execution_success
from ccgp_torch.planning.ompl import plan_path
from ccgp_torch.planning.risk import ObservedRisk, exceeds_budget
from ccgp_torch.planning.validators import GeometricValidator
from ccgp_torch.robots import make_robot
from ccgp_torch.stages import load_world_for


def least_failure(experiment, robot, world, start, goal, args):
    """(margin, seed, failure rate, states) of the searched path that fails least in
    `args.trials` executions, or None when no margin has a path."""
    ends, best = np.array([start, goal]), None
    for margin in args.margins:
        grown = dataclasses.replace(world, robot_radius=world.robot_radius + margin)
        if grown.signed_distance(ends).min() < 0:
            continue
        for seed in range(args.seeds):
            result = plan_path(
                GeometricValidator(grown, robot), world.bounds, ends[0], ends[1],
                planner="RRTstar", time_limit=60.0, max_edges=args.edges, seed=seed,
            )  # fmt: skip
            if not result.solved:
                continue
            flags = execution_success(
                robot, world, result.states, experiment.waypoint_spacing, args.trials, 0
            )
            rate = ObservedRisk.of(flags).rate
            if best is None or rate < best[2]:
                best = (margin, seed, rate, result.states)
    return best


def pair_task(config: Path, row: dict, args) -> dict:
    """One unsolved pair's search, and its best path's failure in `args.check` fresh
    executions (seed 1)."""
    began = time.perf_counter()
    experiment = load_config(ExperimentConfig, config)
    robot = make_robot(experiment.robot)
    world = load_world_for(experiment.robot.kind, experiment.world)
    best = least_failure(experiment, robot, world, row["start"], row["goal"], args)
    out = {"pair": row["pair"], "margin": None}
    if best is not None:
        spacing = experiment.waypoint_spacing
        flags = execution_success(robot, world, best[3], spacing, args.check, 1)
        observed = ObservedRisk.of(flags)
        out |= {"margin": best[0], "seed": best[1], "searched": best[2], "failure": observed.rate}
        out["failures"], out["trials"] = observed.failures, observed.trials
    out["seconds"] = time.perf_counter() - began
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", type=Path, help="a `ccgp evaluate` folder")
    parser.add_argument("--planner", default="risk r4")
    parser.add_argument("--risk", type=float, default=0.01)
    parser.add_argument(
        "--margins", type=float, nargs="+", default=[round(0.5 + 0.05 * k, 2) for k in range(17)]
    )
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--edges", type=int, default=2000)
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--check", type=int, default=4000)
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()

    began = time.perf_counter()
    rows = json.loads((args.run / "results.json").read_text())
    ours = [r for r in rows if r["planner"] == args.planner]
    if not ours:
        raise SystemExit(f"{args.run / 'results.json'}: no rows of planner {args.planner!r}")
    if any(r.get("risk") not in (None, args.risk) for r in ours):
        print(f"note: {args.planner!r} planned to another budget than --risk {args.risk}")
    unsolved = [r for r in ours if not r["solved"]]
    config = args.run / "config.yaml"
    tasks = [(config, r, args) for r in unsolved]
    found = map_tasks(pair_task, tasks, args.workers, desc="pairs")
    (args.run / "reachable_risk.json").write_text(json.dumps(found, indent=1))
    searched = [f for f in found if f["margin"] is not None]
    within = [f for f in searched if f["failure"] <= args.risk]
    beyond = [f for f in searched if exceeds_budget(f["failures"], f["trials"], args.risk)]
    failures = [f["failure"] for f in searched if f["failure"] > args.risk]
    row = {
        "pairs": len(ours),
        "solved": len(ours) - len(unsolved),
        "unsolved": len(unsolved),
        "a path within the budget": len(within),
        "none found (rejected at 5 %)": len(beyond),
        "their least failure": f"{100 * min(failures, default=0):.2f}-"
        f"{100 * max(failures, default=0):.2f} %",
        "no path at any margin": len(found) - len(searched),
    }
    print(markdown_table([row], list(row)))
    for f in found:
        rate = "" if f["margin"] is None else f"{100 * f['failure']:.2f} %"
        print(f"pair {f['pair']}: margin {f['margin']}, check {rate} ({f['seconds']:.0f} s)")
    print(f"({time.perf_counter() - began:.0f} s)")


if __name__ == "__main__":
    main()
