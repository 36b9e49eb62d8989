"""Where the path bound's slack comes from: the per-step probabilities, or Boole's double count.

    make demo                            # once: runs/demo's model
    python benchmarks/risk_slack.py [--pairs 20] [--deltas 0.01 0.05 0.1] [--trials 1000]

In the demo world with the demo's model and plan config (runs/demo): CCGP-MP between `--pairs`
seeded random start/goal pairs at each per-state δ, each path executed `--trials` times. The
model's bound (risk.path_risk_bound: sum_k E[n_k] p_k, calibrated and Gaussian p_k) over the
observed failure splits into two factors:
  - per-step: the bound over the same sum with the executions' own per-step collision
    frequencies (hits_k / visits_k, a perfect per-step model), i.e. over the executions' mean
    number of colliding steps;
  - double count: that mean over the observed failure, i.e. the mean number of colliding steps
    of an execution that collides (Boole counts each of them; a first-passage estimator would
    count one).
Medians over the paths with at least `--min-failures` failures.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from common import markdown_table

from ccgp_torch.config import PlanConfig, load_config
from ccgp_torch.errors import CcgpError
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.risk import path_risk_bound
from ccgp_torch.planning.workflow import plan_once
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import load_world


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", type=Path, default=Path("runs/demo"))
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--deltas", type=float, nargs="+", default=[0.01, 0.05, 0.1])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--min-failures", type=int, default=5)
    args = parser.parse_args()
    began = time.perf_counter()
    base = load_config(PlanConfig, args.run / "plan" / "config.yaml")
    world, robot = load_world(base.world), make_robot(base.robot)
    predictor = load_predictor(args.run / "model", base, world, robot)
    low, high = robot.state_bounds(world).T
    rng = np.random.default_rng(0)
    pairs = [(rng.uniform(low, high), rng.uniform(low, high)) for _ in range(args.pairs)]
    table = []
    for delta in args.deltas:
        ratios: dict[str, list[float]] = {"calibrated": [], "gaussian": [], "steps": []}
        per_step: dict[str, list[float]] = {"calibrated": [], "gaussian": []}
        solved = failed = 0
        for seed, (start, goal) in enumerate(pairs):
            update = {"start": tuple(start), "goal": tuple(goal), "delta": delta, "seed": seed}
            config = base.model_copy(update=update)
            try:
                result, _ = plan_once(config, predictor, world, robot)
            except CcgpError:  # a start or goal that fails the constraint
                continue
            if not result.solved:
                continue
            solved += 1
            spacing = config.waypoint_spacing
            trials = execute_path(robot, world, result.states, args.trials, seed, spacing)
            failures = int((~trials.success).sum())
            if failures < args.min_failures:
                continue
            failed += 1
            observed = failures / args.trials
            steps = trials.hits.sum() / args.trials  # mean colliding steps an execution
            bounds = {}
            for model in ("calibrated", "gaussian"):
                risk = path_risk_bound(predictor, robot, result.states, spacing, seed,
                                       step_model=model)  # fmt: skip
                bounds[model] = float(risk.visits @ risk.p)  # unclipped
                ratios[model].append(bounds[model] / observed)
                per_step[model].append(bounds[model] / steps)
            ratios["steps"].append(steps / observed)
        table.append(
            {
                "δ": delta,
                "paths solved": solved,
                f"with ≥ {args.min_failures} failures": failed,
                "bound / observed (calibrated)": float(np.median(ratios["calibrated"])),
                "bound / observed (Gaussian)": float(np.median(ratios["gaussian"])),
                "per-step factor (calibrated)": float(np.median(per_step["calibrated"])),
                "per-step factor (Gaussian)": float(np.median(per_step["gaussian"])),
                "colliding steps a failed execution": float(np.median(ratios["steps"])),
            }
        )
    print(markdown_table(table, list(table[0])))
    print(f"wall time {time.perf_counter() - began:.0f} s")


if __name__ == "__main__":
    main()
