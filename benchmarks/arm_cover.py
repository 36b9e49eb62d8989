"""An arm's compiled executions (its sphere cover) against its torch executions on one path.

    python benchmarks/arm_cover.py runs/arm7_paths/seed-0-d0.05 [--torch 6000] [--compiled 40000]

The plan folder's config and path; `--torch` executions by execution.execute_path (the arm's
own cylinders, FCL; batches of 1000) and `--compiled` by monte_carlo.compiled_outcomes (the
compiled tracker on ArmRobot.sphere_cover), each from its own seeds. The cover contains the
arm, so its failure should be at least the arm's: the table gives both rates, the two-sided z
of their difference, and where the first collisions fall along the execution (steps, in bins).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from common import markdown_table

from ccgp_torch.config import PlanConfig, load_config
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.monte_carlo import compiled_outcomes
from ccgp_torch.robots import ArmRobot, make_robot
from ccgp_torch.stages import load_world_for
from ccgp_torch.worlds import Scene

BATCH = 1000  # torch executions a batch (memory)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", type=Path, help="a `ccgp plan` folder of an arm")
    parser.add_argument("--torch", type=int, default=6000)
    parser.add_argument("--compiled", type=int, default=40000)
    parser.add_argument("--bins", type=int, nargs="+", default=[0, 50, 100, 120, 140, 200, 1500])
    args = parser.parse_args()
    config = load_config(PlanConfig, args.run / "config.yaml")
    world, robot = load_world_for(config.robot.kind, config.world), make_robot(config.robot)
    assert isinstance(robot, ArmRobot) and isinstance(world, Scene), "an arm's plan in a scene"
    states = np.array(json.loads((args.run / "path.json").read_text())["states"])
    spacing = config.waypoint_spacing

    began = time.perf_counter()
    batches = [
        execute_path(robot, world, states, BATCH, 777 + b, spacing).first_collision
        for b in range(math.ceil(args.torch / BATCH))
    ]
    torch_first, torch_s = np.concatenate(batches)[: args.torch], time.perf_counter() - began

    began = time.perf_counter()
    compiled_first, _ = compiled_outcomes(robot, world, states, spacing, args.compiled, 99)
    compiled_s = time.perf_counter() - began

    rates = [float((f >= 0).mean()) for f in (torch_first, compiled_first)]
    pooled = (rates[0] * args.torch + rates[1] * args.compiled) / (args.torch + args.compiled)
    error = math.sqrt(pooled * (1 - pooled) * (1 / args.torch + 1 / args.compiled))
    z = (rates[1] - rates[0]) / error if error else 0.0
    rows = []
    for name, first, seconds in (
        ("torch (the arm)", torch_first, torch_s),
        ("compiled (its cover)", compiled_first, compiled_s),
    ):
        counts = np.histogram(first[first >= 0], args.bins)[0]
        row = {
            "executions": name,
            "count": len(first),
            "collided": f"{100 * (first >= 0).mean():.2f} %",
        }
        edges = zip(args.bins, args.bins[1:], counts, strict=False)
        row |= {f"steps {a}-{b}": int(c) for a, b, c in edges}
        rows.append(row | {"seconds": round(seconds, 1)})
    print(markdown_table(rows, list(rows[0])))
    print(f"compiled - torch: z = {z:.2f} (a cover should not be significantly below)")


if __name__ == "__main__":
    main()
