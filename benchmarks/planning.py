"""CCGP-MP (RRT) on the paper's density worlds (delta = 1 %) and the demo world, per validator.

    python benchmarks/planning.py [--pairs 10] [--rows 2000] [--time 60] [--trials 200]
        [--validators ...] [--obstacles 10 14 ...] [--no-demo]

Worlds: bounds [-2, 12]^2, 10, 14, ..., 30 obstacles (half 1 x 1 boxes, half r = 0.5 circles,
centres uniform in [0.5, 9.5]^2); start ~ N([-0.25, 10], 0.5^2 I), goal ~ N([11, 0], 0.5^2 I),
redrawn until both satisfy the constraint. One exact GP per world on `--rows` pairs (60 Adam
steps). SHGO (the paper's call, 30-100 ms an edge) plans the first `--shgo-pairs` pairs. Every
(world, validator) runs in a fresh process with the same OMPL seed, so validators that agree
grow the same trees. The demo world (configs/worlds/demo.yaml) plans the demo's start, goal
and delta (5 %; configs/plan/ccgp_rrt.yaml) with OMPL seeds 0 to `--pairs` - 1. Every solved
path is executed `--trials` times by the noisy robot and its controller. Prints planning
time, edges checked, planning time per edge ("edge ms", as the paper's Table I counts it), the
solved rate beside the paper's Table I, and the executions' median success. A validator
"certified@M" plans with an SGPR frozen from the world's exact GP on M pivoted-Cholesky
inducing points (`inducing: M` in a plan config; here without gp.loading's held-out NLL
check).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from common import demo_world, markdown_table, random_world, train_model

from ccgp_torch.chance import threshold
from ccgp_torch.gp import GPPredictor, freeze, load_checkpoint, save_checkpoint
from ccgp_torch.parallel import map_tasks
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import World

DELTA = 0.01
OBSTACLES = [10, 14, 18, 22, 26, 30]
PAPER = {  # Table I: edge evaluation (s), planning time (min)
    10: (0.397, 2.38),
    14: (0.394, 1.87),
    18: (0.393, 2.39),
    22: (0.385, 3.28),
    26: (0.401, 4.70),
    30: (0.406, 4.36),
}
BOUNDS = ((-2.0, 12.0), (-2.0, 12.0))
# The demo's plan (configs/plan/ccgp_rrt.yaml): its start, goal and delta.
DEMO_START, DEMO_GOAL, DEMO_DELTA = np.array([0.5, 0.5]), np.array([9.5, 9.5]), 0.05


def draw_pairs(predictor: GPPredictor, count: int, seed: int) -> list[tuple]:
    """Start/goal pairs around the paper's corners that satisfy the chance constraint, each
    with OMPL seed 0."""
    rng = np.random.default_rng(seed)
    c = threshold(DELTA)
    pairs = []
    while len(pairs) < count:
        s = np.clip(rng.normal([-0.25, 10.0], 0.5), -2, 12)
        g = np.clip(rng.normal([11.0, 0.0], 0.5), -2, 12)
        x = np.stack([s, g])
        mean, var = predictor.predict_numpy(x)
        if np.all(mean / np.sqrt(2 * var) >= c):
            pairs.append((s, g, 0))
    return pairs


def plan_task(
    checkpoint: str,
    world: World,
    validator: str,
    pairs: list,
    delta: float,
    time_limit: float,
    trials: int,
) -> list[dict]:
    """Runs in a fresh process: plan every (start, goal, seed) with one validator, execute."""
    from pydantic import TypeAdapter

    from ccgp_torch.config import LinearRobotConfig, ValidatorConfig
    from ccgp_torch.planning.execution import execute_path
    from ccgp_torch.planning.ompl import plan_path
    from ccgp_torch.planning.registry import build_validator

    model, _ = load_checkpoint(checkpoint)
    kind, _, inducing = validator.partition("@")  # "certified@256": the sparse planning model
    predictor = freeze(model, inducing=int(inducing) if inducing else None)
    config = TypeAdapter(ValidatorConfig).validate_python({"kind": kind})
    robot = make_robot(LinearRobotConfig())
    out = []
    for i, (start, goal, seed) in enumerate(pairs):
        v = build_validator(config, predictor, delta, world, robot)
        r = plan_path(v, world.bounds, start, goal, planner="RRT", time_limit=time_limit, seed=seed)
        success = None
        if r.solved and trials:
            success = float(execute_path(robot, world, r.states, trials, seed=i).success.mean())
        out.append(
            {
                "solved": r.solved,
                "time": r.planning_time_s,
                "edges": v.stats.edges,
                "edge_ms": 1e3 * r.planning_time_s / max(v.stats.edges, 1),
                "success": success,
            }
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=10)
    parser.add_argument("--rows", type=int, default=2000)
    parser.add_argument("--time", type=float, default=60.0, help="time budget per plan, s")
    parser.add_argument(
        "--validators", nargs="+", default=["certified", "dense", "shgo", "geometric"]
    )
    parser.add_argument("--shgo-pairs", type=int, default=10, help="pairs planned with shgo")
    parser.add_argument("--obstacles", type=int, nargs="*", default=OBSTACLES)
    parser.add_argument("--no-demo", action="store_true", help="skip the demo world")
    parser.add_argument("--trials", type=int, default=200, help="executions per solved path")
    args = parser.parse_args()
    worlds = {f"density{n}": n for n in args.obstacles} | ({} if args.no_demo else {"demo": None})
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, count in worlds.items():
            seed = 0 if count is None else count
            if count is None:
                world = demo_world()
            else:
                world = random_world(count // 2, count - count // 2, seed=count, bounds=BOUNDS)
            model, fit_s = train_model(world, args.rows, seed=seed)
            ckpt = Path(tmp) / name
            save_checkpoint(ckpt, model, robot="linear", world_hash=world.content_hash())
            if count is None:
                pairs = [(DEMO_START, DEMO_GOAL, i) for i in range(args.pairs)]
            else:
                pairs = draw_pairs(freeze(model), args.pairs, seed=count)
            for validator in args.validators:
                chosen = pairs[: args.shgo_pairs] if validator == "shgo" else pairs
                delta = DELTA if count else DEMO_DELTA
                task = (str(ckpt), world, validator, chosen, delta, args.time, args.trials)
                (res,) = map_tasks(plan_task, [task], isolated=True)
                solved = [r for r in res if r["solved"]]
                successes = [r["success"] for r in solved if r["success"] is not None]
                rows.append(
                    {
                        "world": name,
                        "validator": validator,
                        "solved": f"{len(solved)}/{len(res)}",
                        "median plan s": float(np.median([r["time"] for r in res])),
                        "median edges": float(np.median([r["edges"] for r in res])),
                        "median edge ms": float(np.median([r["edge_ms"] for r in res])),
                        "median success": float(np.median(successes)) if successes else None,
                        "paper edge s": PAPER.get(count, ("",))[0],
                        "paper plan min": PAPER.get(count, ("", ""))[1],
                    }
                )
                print(rows[-1], flush=True)
    print()
    print(markdown_table(rows, list(rows[0])))


if __name__ == "__main__":
    main()
