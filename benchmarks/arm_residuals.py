"""What the noise adds to an arm's distances, split by what is nearest: a self pair or the world.

    python benchmarks/arm_residuals.py runs/mbm_arm7_20/table_pick/0001

For a problem directory of benchmarks/mbm.py (its data/ and world.yaml), each collected pair's
label d against the exact clearance at its nominal waypoint d_geom (what the geometric mean
gives the GP): the fraction of pairs whose nominal clearance is a self pair's (the self
distance at most the world distance), and the RMS of d - d_geom where a self pair is nearest
and where the world is. A GP fitted to all pairs learns one noise level for both. Also the
quartiles of the self distance at the waypoints.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import markdown_table

from ccgp_torch.data import read_dataset
from ccgp_torch.robots.arm import ArmRobot
from ccgp_torch.stages import load_world_for
from ccgp_torch.worlds.scene import Scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("problem", type=Path, help="a benchmarks/mbm.py problem directory")
    args = parser.parse_args()
    data = read_dataset(args.problem / "data")
    world = load_world_for("arm", args.problem / "world.yaml")
    kinematics = data.meta.kinematics
    arm = ArmRobot.from_kinematics(kinematics)
    without_self = ArmRobot.from_kinematics(kinematics.model_copy(update={"self_collision": False}))
    empty = Scene(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    x = data.inputs.double()
    residual = data.distances.double().numpy() - arm.clearance(world, x).numpy()
    self_nearest = arm.clearance(empty, x).numpy() <= without_self.clearance(world, x).numpy()
    rows = [
        {
            "nearest": name,
            "pairs": int(mask.sum()),
            "fraction": f"{100 * mask.mean():.1f} %",
            "RMS of d - d_geom (mm)": 1e3 * float(np.sqrt(np.mean(residual[mask] ** 2))),
        }
        for name, mask in (("a self pair", self_nearest), ("the world", ~self_nearest))
        if mask.any()
    ]
    quartiles = 1e3 * np.percentile(arm.clearance(empty, x).numpy(), [25, 50, 75])
    print(f"{args.problem}: {len(x)} pairs, label {data.meta.label}")
    print(
        "self distance at the waypoints, quartiles (mm): "
        + " / ".join(f"{v:.1f}" for v in quartiles)
    )
    print(markdown_table(rows, list(rows[0])))


if __name__ == "__main__":
    main()
