"""The Dubins car's certified curve check: closed-form poses against OMPL's interpolation.

    ccgp collect configs/collect/dubins.yaml --out runs/dubins/data
    ccgp train configs/train/dubins.yaml --data runs/dubins/data --out runs/dubins/model
    python benchmarks/dubins_curve.py [--model runs/dubins/model] [--edges 1500]

Plans configs/plan/dubins_rrt.yaml (RRT, certified validator, delta 5 %) twice with the same
seed and an edge budget: with the curve's poses in closed form (robots/dubins_path.py, as
shipped) and with one OMPL interpolate call per pose (as before). Both check the same curves,
so the trees are the same; the per-call time of checkMotion (the curve check and the bounds
check of its poses) is recorded for every edge. Prints median and p95 ms per edge.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from common import markdown_table

from ccgp_torch import planning
from ccgp_torch.config import PlanConfig, load_config
from ccgp_torch.parallel import intra_op_threads
from ccgp_torch.plan_execute import load_predictor, plan_once
from ccgp_torch.robots import make_robot
from ccgp_torch.robots.dubins_path import DubinsSegments
from ccgp_torch.worlds import load_world

REPO = Path(__file__).resolve().parents[1]


def run(config: PlanConfig, model: Path, closed_form: bool) -> dict:
    world, robot = load_world(config.world), make_robot(config.robot)
    times: list[float] = []
    check = planning.CCGPMotionValidator.checkMotion
    matches = DubinsSegments.matches

    def timed(self, s1, s2):
        t0 = time.perf_counter()
        valid = check(self, s1, s2)
        times.append(time.perf_counter() - t0)
        return valid

    planning.CCGPMotionValidator.checkMotion = timed
    if not closed_form:
        DubinsSegments.matches = lambda *args, **kwargs: False  # OMPL's interpolate per pose
    try:
        with intra_op_threads(config.threads):
            predictor = load_predictor(model, config, world, robot)
            result, validator = plan_once(config, predictor, world, robot)
    finally:
        planning.CCGPMotionValidator.checkMotion = check
        DubinsSegments.matches = matches
    ms = 1e3 * np.array(times)
    return {
        "curve poses": "closed form" if closed_form else "OMPL interpolate",
        "edges": len(ms),
        "median ms": float(np.median(ms)),
        "p95 ms": float(np.percentile(ms, 95)),
        "valid": validator.stats.valid_edges,
        "tree vertices": len(result.tree_vertices),
        "solved": result.solved,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", type=Path, default=REPO / "runs" / "dubins" / "model")
    parser.add_argument("--edges", type=int, default=1500)
    args = parser.parse_args()
    config = load_config(
        PlanConfig,
        REPO / "configs" / "plan" / "dubins_rrt.yaml",
        [f"edges={args.edges}", "time=120", "trials=0"],
    )
    rows = [run(config, args.model, closed) for closed in (False, True)]
    print(markdown_table(rows, list(rows[0])))
    print(f"speed-up of the median: {rows[0]['median ms'] / rows[1]['median ms']:.1f}x")


if __name__ == "__main__":
    main()
