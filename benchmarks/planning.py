"""CCGP-MP (RRT, delta = 1 %) on the paper's density worlds, with each validator.

    python benchmarks/planning.py [--pairs 10] [--rows 2000] [--time 60] [--validators ...]

Worlds: bounds [-2, 12]^2, 10, 14, ..., 30 obstacles (half 1 x 1 boxes, half r = 0.5 circles,
centres uniform in [0.5, 9.5]^2); start ~ N([-0.25, 10], 0.5^2 I), goal ~ N([11, 0], 0.5^2 I),
redrawn until both satisfy the constraint. One exact GP per world on `--rows` pairs (60 Adam
steps). SHGO (the paper's call, 30-100 ms an edge) plans the first `--shgo-pairs` pairs. Every
(world, validator) runs in a fresh process with the same OMPL seed, so validators that agree
grow the same trees. Prints planning time, edges checked, planning time per edge ("edge ms", as
the paper's Table I counts it) and the solved rate beside the paper's Table I. A validator
"certified@M" plans with an SGPR frozen from the world's exact GP on M pivoted-Cholesky
inducing points (`inducing: M` in a plan config).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from common import markdown_table, random_world, train_model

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


def draw_pairs(predictor: GPPredictor, count: int, seed: int) -> list[tuple]:
    """Start/goal pairs around the paper's corners that satisfy the chance constraint."""
    rng = np.random.default_rng(seed)
    c = threshold(DELTA)
    pairs = []
    while len(pairs) < count:
        s = np.clip(rng.normal([-0.25, 10.0], 0.5), -2, 12)
        g = np.clip(rng.normal([11.0, 0.0], 0.5), -2, 12)
        x = np.stack([s, g])
        mean, var = predictor.predict_numpy(x)
        if np.all(mean / np.sqrt(2 * var) >= c):
            pairs.append((s, g))
    return pairs


def plan_task(
    checkpoint: str, world: World, validator: str, pairs: list, time_limit: float
) -> list[dict]:
    """Runs in a fresh process: plan every pair with one validator."""
    from pydantic import TypeAdapter

    from ccgp_torch.config import LinearRobotConfig, ValidatorConfig
    from ccgp_torch.plan_execute import build_validator
    from ccgp_torch.planning import plan_path

    model, _ = load_checkpoint(checkpoint)
    kind, _, inducing = validator.partition("@")  # "certified@256": the sparse planning model
    predictor = freeze(model, inducing=int(inducing) if inducing else None)
    config = TypeAdapter(ValidatorConfig).validate_python({"kind": kind})
    out = []
    for start, goal in pairs:
        v = build_validator(config, predictor, DELTA, world, make_robot(LinearRobotConfig()))
        r = plan_path(
            v, np.array(BOUNDS), start, goal, planner="RRT", time_limit=time_limit, seed=0
        )
        edges = max(v.stats.edges, 1)
        out.append(
            {
                "solved": r.solved,
                "time": r.planning_time_s,
                "edges": v.stats.edges,
                "edge_ms": 1e3 * r.planning_time_s / edges,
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
    parser.add_argument("--obstacles", type=int, nargs="+", default=OBSTACLES)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for count in args.obstacles:
            world = random_world(count // 2, count - count // 2, seed=count, bounds=BOUNDS)
            model, fit_s = train_model(world, args.rows, seed=count)
            ckpt = Path(tmp) / f"w{count}"
            save_checkpoint(ckpt, model, robot="linear", world_hash=world.content_hash())
            pairs = draw_pairs(freeze(model), args.pairs, seed=count)
            for validator in args.validators:
                chosen = pairs[: args.shgo_pairs] if validator == "shgo" else pairs
                task = (str(ckpt), world, validator, chosen, args.time)
                (res,) = map_tasks(plan_task, [task], isolated=True)
                solved = [r for r in res if r["solved"]]
                rows.append(
                    {
                        "obstacles": count,
                        "validator": validator,
                        "solved": f"{len(solved)}/{len(res)}",
                        "median plan s": float(np.median([r["time"] for r in res])),
                        "median edges": float(np.median([r["edges"] for r in res])),
                        "median edge ms": float(np.median([r["edge_ms"] for r in res])),
                        "paper edge s": PAPER.get(count, ("",))[0],
                        "paper plan min": PAPER.get(count, ("", ""))[1],
                    }
                )
                print(rows[-1], flush=True)
    print()
    print(markdown_table(rows, list(rows[0])))


if __name__ == "__main__":
    main()
