"""The Dubins car's certified curve check: closed-form poses against OMPL's interpolation.

    ccgp collect configs/collect/dubins.yaml --out runs/dubins/data
    ccgp train configs/train/dubins.yaml --data runs/dubins/data --out runs/dubins/model
    python benchmarks/dubins_curve.py [--model runs/dubins/model] [--edges 1500] [--repeats 5]

Plans configs/plan/dubins_rrt.yaml (RRT, certified validator, delta 5 %) three times with the
same seed and an edge budget: with one OMPL interpolate call per pose (the numpy walk), with
the curve's poses in closed form (robots/dubins_path.py) and the numpy walk, and with the
closed form and the compiled walk (compiled_walk.py, as shipped). All check the same curves,
so the trees are the same; the per-call time of checkMotion (the curve check and the bounds
check of its poses) is recorded for every edge. Prints median and p95 ms per edge over
`--repeats` plans per mode.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from common import markdown_table

from ccgp_torch.config import PlanConfig, load_config
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.parallel import intra_op_threads
from ccgp_torch.planning import compiled_walk, ompl
from ccgp_torch.planning.workflow import plan_once
from ccgp_torch.robots import make_robot
from ccgp_torch.robots.dubins_path import DubinsSegments
from ccgp_torch.worlds import load_world

REPO = Path(__file__).resolve().parents[1]


MODES = ("OMPL interpolate, numpy walk", "closed form, numpy walk", "closed form, compiled walk")


def run(config: PlanConfig, model: Path, mode: str) -> dict:
    world, robot = load_world(config.world), make_robot(config.robot)
    times: list[float] = []
    check = ompl.CCGPMotionValidator.checkMotion
    matches, supports = DubinsSegments.matches, compiled_walk.supports

    def timed(self, s1, s2):
        t0 = time.perf_counter()
        valid = check(self, s1, s2)
        times.append(time.perf_counter() - t0)
        return valid

    ompl.CCGPMotionValidator.checkMotion = timed
    if mode.startswith("OMPL"):
        DubinsSegments.matches = lambda *args, **kwargs: False  # OMPL's interpolate per pose
    if mode.endswith("numpy walk"):
        compiled_walk.supports = lambda predictor: False
    try:
        with intra_op_threads(config.threads):
            predictor = load_predictor(model, config, world, robot)
            result, validator = plan_once(config, predictor, world, robot)
    finally:
        ompl.CCGPMotionValidator.checkMotion = check
        DubinsSegments.matches, compiled_walk.supports = matches, supports
    ms = 1e3 * np.array(times)
    return {
        "curve poses, walk": mode,
        "edges": len(ms),
        "median ms": float(np.median(ms)),
        "p95 ms": float(np.percentile(ms, 95)),
        "times": ms,
        "g-evals / edge": validator.stats.evaluations / max(validator.stats.edges, 1),
        "valid": validator.stats.valid_edges,
        "tree vertices": len(result.tree_vertices),
        "solved": result.solved,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", type=Path, default=REPO / "runs" / "dubins" / "model")
    parser.add_argument("--edges", type=int, default=1500)
    parser.add_argument("--repeats", type=int, default=5, help="plans per mode, interleaved")
    args = parser.parse_args()
    config = load_config(
        PlanConfig,
        REPO / "configs" / "plan" / "dubins_rrt.yaml",
        [f"edges={args.edges}", "time=120", "trials=0"],
    )
    # Interleaved repeats, pooled per mode: this machine's speed drifts by up to 1.5x over
    # seconds, so one pass per mode would compare different phases.
    runs = [[run(config, args.model, mode) for mode in MODES] for _ in range(args.repeats)]
    rows = []
    for i in range(len(MODES)):
        times = np.concatenate([rep[i].pop("times") for rep in runs])
        row = runs[0][i] | {"median ms": float(np.median(times))}
        rows.append(row | {"p95 ms": float(np.percentile(times, 95))})
    print(markdown_table(rows, list(rows[0])))


if __name__ == "__main__":
    main()
