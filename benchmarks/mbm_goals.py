"""Which MBM goals pass the chance constraint, per model and calibration, without planning.

    python benchmarks/mbm_goals.py runs/mbm_arm7_focus_bins [--bins 1 3] [--delta 0.05]

For every problem directory of a benchmarks/mbm.py run (its model/ and world.yaml), the
checkpoint's predictor at the problem's goal with its conformal quantiles in each of `--bins`
bins of E[d] (train's calibration_bins, applied to the checkpoint's own held-out pairs): how
many goals pass g >= c(delta) (a refused goal is a problem CCGP-MP turns down), and the median
P(d < 0) at the goals. Beside it, the goal's hover success from benchmarks/mbm_goal_hover.py's
results, when `--hover` names them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from common import markdown_table

from ccgp_torch.gp import load_checkpoint
from ccgp_torch.gp.loading import frozen_predictor
from ccgp_torch.mbm import cache_dir, problems
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.robots.arm import ArmRobot
from ccgp_torch.stages import load_world_for
from ccgp_torch.worlds.moveit import motion_plan_request


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", type=Path, help="a benchmarks/mbm.py --out directory")
    parser.add_argument("--bins", type=int, nargs="+", default=[1, 3])
    parser.add_argument("--delta", type=float, default=0.05)
    parser.add_argument("--hover", type=Path, help="a benchmarks/mbm_goal_hover.py hover.json")
    parser.add_argument("--cache", type=Path, default=None)
    args = parser.parse_args()
    hover = json.loads(args.hover.read_text()) if args.hover else {}
    table = []
    for family in sorted(p.name for p in args.run.iterdir() if p.is_dir()):
        dirs = sorted(d for d in (args.run / family).glob("[0-9]*") if (d / "model").is_dir())
        count = max(int(d.name) for d in dirs)
        listed = {p.index: p for p in problems(family, count, args.cache or cache_dir())}
        passed = {b: [] for b in args.bins}
        risk = {b: [] for b in args.bins}
        for directory in dirs:
            model, meta = load_checkpoint(directory / "model")
            arm = ArmRobot.from_kinematics(meta.kinematics)
            world = load_world_for("arm", directory / "world.yaml")
            problem = listed[int(directory.name)]
            _, goal = motion_plan_request(problem.request, arm.chain.get_joint_parameter_names())
            goal = np.asarray(goal, dtype=np.float64)
            for b in args.bins:
                binned = meta.model_copy(update={"calibration_bins": b})
                predictor = frozen_predictor(directory / "model", model, binned, world, arm)
                validator = CertifiedValidator(predictor, args.delta)
                passed[b].append(validator.check_state(goal))
                mean, var = predictor.predict_numpy(goal[None])
                risk[b].append(float(predictor.collision_probability(mean, var)[0]))
        row = {"family": family, "problems": len(dirs)}
        for b in args.bins:
            row[f"goals passing, {b} bin(s)"] = f"{sum(passed[b])} of {len(dirs)}"
            row[f"median P(d < 0) at the goal, {b} bin(s)"] = f"{100 * np.median(risk[b]):.1f} %"
        if family in hover:
            rates = np.asarray(hover[family])[[int(d.name) - 1 for d in dirs]]
            row["median hover failure"] = f"{100 * (1 - np.median(rates)):.1f} %"
        table.append(row)
    print(markdown_table(table, list(table[0])))


if __name__ == "__main__":
    main()
