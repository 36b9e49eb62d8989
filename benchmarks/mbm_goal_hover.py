"""How safe is an MBM goal itself under the arm's noise? An upper bound on any path's success.

    python benchmarks/mbm_goal_hover.py [--families table_pick box bookshelf_small]
                                        [--problems 20] [--trials 1000]
                                        [--motion-noise 0.001] [--observation-noise 1e-4]
                                        [--out runs/mbm_goal_hover]

Every execution ends the same way whatever path led there: once its target is the goal, the
tracker steps towards it (the LQR gain is 0.99, so a step lands at the goal plus that step's
motion noise and the estimate's error) until the estimate is within `goal_tolerance` of it.
With the arm7 noise a step's noise (0.032 rad a joint, 0.084 rad over seven joints) exceeds
the 0.05 rad tolerance, so the arm hovers around the goal for several steps, each a fresh draw
of the noise there. Executing the one-waypoint path [goal] (the arm starts at the goal, as if
it had just arrived with no error) measures that hover alone: its success rate bounds what any
planner's path to that goal can reach, up to the arrival's own error. Per family: the median
hover success over the problems, and how many problems' hovers succeed at least 95 % of the time.
No GP is involved: the execution trials' swept collision check against the problem's scene.
Each problem's hover success goes to `--out`/hover.json.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from common import markdown_table
from mbm import REPO, noisy_panda, write_world

from ccgp_torch.files import atomic_write_json
from ccgp_torch.mbm import cache_dir, problems
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.robots import make_robot
from ccgp_torch.stages import load_world_for
from ccgp_torch.worlds.moveit import motion_plan_request

COLUMNS = ["family", "problems", "median hover success", "hover success >= 95 %", "worst", "best"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--families", nargs="+", default=["table_pick", "box", "bookshelf_small"])
    parser.add_argument("--problems", type=int, default=20)
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--motion-noise", type=float, help="rad^2 a step (default: arm7's)")
    parser.add_argument("--observation-noise", type=float, help="rad^2 (default: arm7's)")
    parser.add_argument("--cache", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=REPO / "runs" / "mbm_goal_hover")
    args = parser.parse_args()
    noise = {"motion_noise": args.motion_noise, "observation_noise": args.observation_noise}
    arm = make_robot(noisy_panda(noise))
    names = arm.chain.get_joint_parameter_names()
    table, results, began = [], {}, time.perf_counter()
    for family in args.families:
        rates = []
        for problem in problems(family, args.problems, args.cache or cache_dir()):
            world = write_world(problem, args.out / family / f"{problem.index:04d}.yaml")
            _, goal = motion_plan_request(problem.request, names)
            scene = load_world_for("arm", world)
            trials = execute_path(arm, scene, np.asarray(goal)[None], args.trials, problem.index)
            rates.append(trials.success_rate)
            print(f"{family} {problem.index}: hover success {trials.success_rate:.3f}", flush=True)
        results[family] = rates
        rates = np.asarray(rates)
        values = [
            family,
            len(rates),
            f"{100 * np.median(rates):.1f} %",
            f"{int((rates >= 0.95).sum())} of {len(rates)}",
            f"{100 * rates.min():.1f} %",
            f"{100 * rates.max():.1f} %",
        ]
        table.append(dict(zip(COLUMNS, values, strict=True)))
    atomic_write_json(args.out / "hover.json", results)
    print(markdown_table(table, COLUMNS))
    print(f"wall time {time.perf_counter() - began:.0f} s")


if __name__ == "__main__":
    main()
