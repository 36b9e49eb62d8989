"""The forward-kinematics kernel against the RBF on joint angles, for both shipped arms.

    python benchmarks/fk_vs_rbf.py [--sizes 500 2000] [--test 2000] [--out fk_vs_rbf.json]

For each arm (planar 3-link in configs/worlds/arm3_shelf.yaml, 7-DoF in arm7_table.yaml) the
collect stage's `collect_pairs` gives N training pairs (noisy joint-space rollouts, distances
at the estimate, as the paper labels them); both kernels are fitted to the same pairs (exact GP,
at most 100 L-BFGS steps). The test set is `--test` configurations drawn uniformly within the
joint limits, labelled with the exact clearance. Reported on it: RMSE, NLL (predictive
variance), and at delta = 5 % the false-accept rate (of the configurations in collision, the
fraction the chance constraint g >= c passes) and the false-reject rate (of the free ones with
clearance >= 5 cm, the fraction it refuses).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import torch
from common import markdown_table

from ccgp_torch.chance import threshold
from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import ArmRobotConfig
from ccgp_torch.gp import GPPredictor, fit_exact_gp, freeze
from ccgp_torch.gp.features import FeatureMap, ForwardKinematicsFeatures
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import load_world

WORLDS = Path(__file__).resolve().parents[1] / "configs" / "worlds"
ARMS = {
    "planar 3-link": (ArmRobotConfig(urdf="planar_arm_3.urdf"), WORLDS / "arm3_shelf.yaml"),
    "7-DoF": (ArmRobotConfig(urdf="arm_7dof.urdf"), WORLDS / "arm7_table.yaml"),
}
DELTA = 0.05
FREE_MARGIN = 0.05


def scores(predictor: GPPredictor, x: torch.Tensor, d: torch.Tensor) -> dict[str, float]:
    mean, var = predictor.predict(x)
    err = mean - d
    g = mean / torch.sqrt(2 * var)
    passes = g >= threshold(DELTA)
    return {
        "rmse": float(err.square().mean().sqrt()),
        "nll": float((0.5 * (err.square() / var + torch.log(2 * math.pi * var))).mean()),
        "false_accept": float(passes[d < 0].double().mean()),
        "false_reject": float((~passes[d >= FREE_MARGIN]).double().mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", nargs="+", type=int, default=[500, 2000])
    parser.add_argument("--test", type=int, default=2000)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    results = []
    for arm_name, (config, world_path) in ARMS.items():
        robot, world = make_robot(config), load_world(world_path)
        x, d = collect_pairs(robot, world, max(args.sizes), 0, "estimate", 0.0, 0.1, 100)
        bounds = torch.as_tensor(robot.state_bounds(world))
        u = torch.rand(args.test, robot.state_dim, generator=torch.Generator().manual_seed(1))
        x_test = bounds[:, 0] + u.double() * (bounds[:, 1] - bounds[:, 0])
        d_test = robot.clearance(world, x_test)
        fk = ForwardKinematicsFeatures(robot.kinematics)
        for n in args.sizes:
            for kernel, features in (("rbf", FeatureMap()), ("fk", fk)):
                t0 = time.perf_counter()
                model, _ = fit_exact_gp(
                    features(x[:n]),
                    d[:n],
                    iterations=100,
                    learning_rate=0.1,
                    optimizer="lbfgs",
                    ard=kernel == "rbf",
                    progress=False,
                )
                fit = time.perf_counter() - t0
                s = scores(freeze(model, features=features), x_test, d_test)
                results.append({"arm": arm_name, "N": n, "kernel": kernel, "fit_s": fit, **s})
                print(results[-1], flush=True)
        print(f"{arm_name}: {100 * float((d_test < 0).double().mean()):.1f} % of test in collision")
    rows = [
        {
            **r,
            "RMSE (m)": f"{r['rmse']:.3f}",
            "NLL": f"{r['nll']:.2f}",
            "false accept %": f"{100 * r['false_accept']:.1f}",
            "false reject %": f"{100 * r['false_reject']:.1f}",
            "fit s": f"{r['fit_s']:.1f}",
        }
        for r in results
    ]
    columns = ["arm", "N", "kernel", "RMSE (m)", "NLL", "false accept %", "false reject %", "fit s"]
    print(markdown_table(rows, columns))
    if args.out:
        args.out.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
