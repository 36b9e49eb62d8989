"""What a Monte Carlo path estimate costs on the Panda: 1000 compiled executions a path.

    ccgp mbm fetch                       # once: the problems and the Panda into the cache
    python benchmarks/risk_cost.py [--families table_pick box bookshelf_small] [--problems 10]
                                   [--motion-noise 1e-5] [--observation-noise 1e-6]
                                   [--trials 1000] [--repeats 5] [--plans runs/panda3/plan ...]
                                   [--models runs/mbm_risk] [--early 400]

Per MotionBenchMaker problem: RRTConnect with the plain collision check (OMPL's defaults, seed
= the problem's index, 5 s) plans the spherized Panda's path, and monte_carlo_risk estimates its
risk `--repeats` times (seeds 0, 1, ...) with the arm's noise (default 3 mrad a step); the
least wall time of those is the path's cost (timeit's rule: the others are the same work
plus whatever else the machine did). `--models` adds CCGP-MP's path of each problem
that has a model there (benchmarks/mbm.py's folders, FAMILY/NNNN/{model, world.yaml}; the
per-state plan of configs/plan/panda.yaml at its δ): the paths a budget's rounds estimate.
`--plans` adds `ccgp plan` folders of an arm (their config's robot, world and path). Per
family: paths, the median and largest cost, and the median and mean observed failure (seed
0's executions) and the paths failing more than 5 % of them. `--early N` adds what an estimate
that stopped after N executions when none of them failed would cost (not the shipped
estimator: a what-if for issue 35's 50 ms): the median, and the paths that would stop.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from common import markdown_table
from mbm import CONFIGS, noisy_panda, write_world

from ccgp_torch.config import PlanConfig, load_config, replace_fields
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.mbm import problems
from ccgp_torch.planning.monte_carlo import monte_carlo_risk
from ccgp_torch.planning.ompl import plan_path
from ccgp_torch.planning.validators import GeometricValidator
from ccgp_torch.planning.workflow import plan_once
from ccgp_torch.robots import make_robot
from ccgp_torch.stages import load_world_for
from ccgp_torch.worlds.moveit import motion_plan_request


def least_ms(robot, world, states: np.ndarray, spacing: float, trials: int, repeats: int):
    """The least milliseconds of `repeats` estimates of the path (seeds 0, 1, ...), and seed
    0's estimate."""
    seconds, risks = [], []
    for seed in range(repeats):
        began = time.perf_counter()
        risks.append(monte_carlo_risk(robot, world, states, spacing, seed, trials=trials))
        seconds.append(time.perf_counter() - began)
    return 1000 * min(seconds), risks[0]


def timed(robot, world, states, spacing: float, trials: int, repeats: int, early: int) -> dict:
    """The path's cost and the failure seed 0's executions observed (after one estimate to
    compile); with `early`, whether none of seed 0's first `early` executions failed and the
    cost of an estimate that would stop there."""
    monte_carlo_risk(robot, world, states, spacing, 0, trials=2)
    ms, risk = least_ms(robot, world, states, spacing, trials, repeats)
    row = {"ms": ms, "failure": risk.rate}
    if early:  # seed 0's first `early` executions are its estimate's first ones
        early_ms, first = least_ms(robot, world, states, spacing, early, repeats)
        row["stops"] = first.failures == 0
        row["early ms"] = early_ms if row["stops"] else ms
    return row


PLAN = CONFIGS / "plan" / "panda.yaml"  # CCGP-MP's settings, and the waypoint spacing


def requests(args, arm):
    """(family, problem, start, goal) of each problem asked for."""
    names = arm.chain.get_joint_parameter_names()
    for family in args.families:
        for problem in problems(family, args.problems):
            start, goal = motion_plan_request(problem.request, names)
            yield family, problem, np.array(start), np.array(goal)


def mbm_paths(args, arm, out: Path):
    """(family, robot, scene, path, waypoint spacing) of each problem's plain RRTConnect path."""
    spacing = load_config(PlanConfig, PLAN).waypoint_spacing
    for family, problem, start, goal in requests(args, arm):
        scene = load_world_for("arm", write_world(problem, out / f"{family}-{problem.index}.yaml"))
        result = plan_path(
            GeometricValidator(scene, arm), arm.state_bounds(scene), start, goal,
            planner="RRTConnect", time_limit=5.0, seed=problem.index,
        )  # fmt: skip
        if result.solved:
            yield family, arm, scene, result.states, spacing


def ccgp_paths(args, robot, arm, models: Path):
    """(family, robot, scene, path, waypoint spacing) of CCGP-MP's path of each problem with a
    model in `models` (`robot`: the arm's config)."""
    plan = load_config(PlanConfig, PLAN)
    for family, problem, start, goal in requests(args, arm):
        folder = models / family / f"{problem.index:04d}"
        if not (folder / "model").exists():
            continue
        fields = {"start": tuple(start), "goal": tuple(goal), "seed": problem.index}
        config = replace_fields(
            plan, "risk_cost.py", world=folder / "world.yaml", robot=robot, **fields
        )
        scene = load_world_for("arm", config.world)
        predictor = load_predictor(folder / "model", config, scene, arm)
        result, _ = plan_once(config, predictor, scene, arm)
        if result.solved:
            yield f"{family} (CCGP-MP)", arm, scene, result.states, config.waypoint_spacing


def plan_folders(folders: list[Path]):
    """(name, robot, world, path, waypoint spacing) of each `ccgp plan` folder."""
    for folder in folders:
        config = load_config(PlanConfig, folder / "config.yaml")
        world = load_world_for(config.robot.kind, config.world)
        states = np.array(json.loads((folder / "path.json").read_text())["states"])
        yield str(folder), make_robot(config.robot), world, states, config.waypoint_spacing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--families", nargs="+", default=["table_pick", "box", "bookshelf_small"])
    parser.add_argument("--problems", type=int, default=10)
    parser.add_argument("--motion-noise", type=float, default=1e-5)
    parser.add_argument("--observation-noise", type=float, default=1e-6)
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--plans", type=Path, nargs="*", default=[])
    parser.add_argument("--models", type=Path, help="benchmarks/mbm.py's --out, for CCGP-MP paths")
    parser.add_argument("--early", type=int, default=0, help="also: stop at N when none failed")
    parser.add_argument("--out", type=Path, default=Path("runs/risk_cost"))
    args = parser.parse_args()

    began = time.perf_counter()
    groups: dict[str, list[dict]] = {}
    noise = {"motion_noise": args.motion_noise, "observation_noise": args.observation_noise}
    robot = noisy_panda(noise)
    arm = make_robot(robot)
    paths = [*plan_folders(args.plans), *(mbm_paths(args, arm, args.out) if args.problems else [])]
    paths += ccgp_paths(args, robot, arm, args.models) if args.models else []
    for name, robot, world, states, spacing in paths:
        row = timed(robot, world, states, spacing, args.trials, args.repeats, args.early)
        groups.setdefault(name, []).append(row)
    rows = [
        {
            "paths": name,
            "count": len(found),
            "median ms": round(float(np.median([r["ms"] for r in found])), 1),
            "largest ms": round(max(r["ms"] for r in found), 1),
            "median failure": f"{100 * float(np.median([r['failure'] for r in found])):.1f} %",
            "mean failure": f"{100 * float(np.mean([r['failure'] for r in found])):.1f} %",
            "failing > 5 %": sum(r["failure"] > 0.05 for r in found),
        }
        | (
            {
                f"median ms, early {args.early}": round(
                    float(np.median([r["early ms"] for r in found])), 1
                ),
                f"stop at {args.early}": sum(r["stops"] for r in found),
            }
            if args.early
            else {}
        )
        for name, found in groups.items()
    ]
    every = [r["ms"] for found in groups.values() for r in found]
    print(markdown_table(rows, list(rows[0])))
    print(f"all {len(every)} paths: median {np.median(every):.1f} ms, largest {max(every):.1f} ms")
    print(f"({time.perf_counter() - began:.0f} s)")


if __name__ == "__main__":
    main()
