"""Path risk speed: 1000 executions of a 20 m linear-robot path, and the model's risk bound.

    python benchmarks/risk.py [--trials 1000] [--repeats 5]

The issue's target: 1000 batched executions of a 20 m path in <= 1 s on this 2-core machine
(execution.execute_path: the tracker, the Kalman filter and the exact swept collision check
of every step). The bound (risk.path_risk_bound) is timed on the same path with an exact GP
of 1600 pairs (geometric mean, conformal quantiles from 400 held-out pairs, label swept),
World: configs/worlds/random10.yaml. Medians of `repeats` runs.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import DEMO_WORLD, markdown_table

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import LinearRobotConfig
from ccgp_torch.gp import fit_exact_gp, freeze
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.risk import path_risk_bound
from ccgp_torch.polylines import path_length
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import load_world

WORLD = DEMO_WORLD.parent / "random10.yaml"

PATH = np.array([[0.5, 0.5], [9.5, 0.5], [9.5, 9.5], [7.5, 9.5]])  # 20 m


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    world, robot = load_world(WORLD), make_robot(LinearRobotConfig())
    x, d = collect_pairs(robot, world, 2000, 0, "true", 2.0, 0.5, 100, label="swept")
    geometric = GeometricMean(robot, world)
    model, _ = fit_exact_gp(
        x[:1600], d[:1600] - geometric(x[:1600]), 60, 0.1, False, prior_mean="geometric"
    )
    predictor = freeze(model, geometric=geometric)
    predictor.calibrate(x[1600:], d[1600:])
    run = lambda: execute_path(robot, world, PATH, args.trials, seed=0)  # noqa: E731
    bound = lambda: path_risk_bound(predictor, robot, PATH, 0.5, seed=0)  # noqa: E731
    steps = float(np.mean(run().steps))
    rows = [
        {
            "what": f"{args.trials} executions (execute_path)",
            "path (m)": path_length(PATH),
            "steps per execution": steps,
            "median s": median_time(run, args.repeats),
        },
        {
            "what": "risk bound (path_risk_bound, 256 tracker rollouts)",
            "path (m)": path_length(PATH),
            "steps per execution": float(bound().visits.sum()),
            "median s": median_time(bound, args.repeats),
        },
    ]
    print(markdown_table(rows, list(rows[0])))


if __name__ == "__main__":
    main()
