"""Collection speed: (state, distance) pairs per second for the linear robot and the arms.

    python benchmarks/collect.py [--pairs 200000] [--batches 100 1000 4000] [--workers 1 2]
                                 [--arm-pairs 20000]

In process: `collect_pairs` (the batched rollouts + signed distance) at several robots per
batch. Sharded: the collect stage's `collect_dataset` (shards of 50,000 pairs written to disk
atomically) on the local process pool with 1 and 2 workers. World: configs/worlds/random10.yaml.
The issue's target: >= 50,000 pairs/s on this 2-core machine. Then the two shipped arms in their
scenes (configs/collect/arm3.yaml and arm7.yaml), in process, 100 robots per batch: there the
python-fcl distance queries, not the rollouts, set the pace.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from common import markdown_table

from ccgp_torch.collect import collect_dataset, collect_pairs
from ccgp_torch.config import CollectConfig, LinearRobotConfig, load_config
from ccgp_torch.data import DatasetMeta
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import load_world

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
WORLD = CONFIGS / "worlds" / "random10.yaml"
ARMS = {"planar 3-link arm": "arm3.yaml", "7-DoF arm": "arm7.yaml"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=200_000)
    parser.add_argument("--batches", type=int, nargs="+", default=[100, 1000, 4000])
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--arm-pairs", type=int, default=20_000)
    args = parser.parse_args()
    world, robot = load_world(WORLD), make_robot(LinearRobotConfig())
    opts = {"label_state": "estimate", "label": "state", "line_margin": 2.0}
    opts["waypoint_spacing"] = 0.5
    rows = []
    for batch in args.batches:
        t0 = time.perf_counter()
        collect_pairs(robot, world, args.pairs, 0, robots_per_batch=batch, **opts)
        dt = time.perf_counter() - t0
        rows.append(
            {
                "mode": "in process",
                "robots per batch": batch,
                "workers": 1,
                "pairs": args.pairs,
                "s": dt,
                "pairs/s": args.pairs / dt,
            }
        )
        print(rows[-1], flush=True)
    for workers in args.workers:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            collect_dataset(
                Path(tmp),
                robot,
                world,
                samples=args.pairs,
                seed=0,
                robots_per_batch=max(args.batches),
                shard_size=50_000,
                workers=workers,
                meta=DatasetMeta(robot="linear"),
                **opts,
            )
            dt = time.perf_counter() - t0
        rows.append(
            {
                "mode": "sharded, to disk",
                "robots per batch": max(args.batches),
                "workers": workers,
                "pairs": args.pairs,
                "s": dt,
                "pairs/s": args.pairs / dt,
            }
        )
        print(rows[-1], flush=True)
    for name, file in ARMS.items():
        config = load_config(CollectConfig, CONFIGS / "collect" / file)
        arm, scene = make_robot(config.robot), load_world(config.world)
        t0 = time.perf_counter()
        collect_pairs(arm, scene, args.arm_pairs, 0, "estimate", 0.0, 0.1, 100)
        dt = time.perf_counter() - t0
        rows.append(
            {
                "mode": f"in process, {name}",
                "robots per batch": 100,
                "workers": 1,
                "pairs": args.arm_pairs,
                "s": dt,
                "pairs/s": args.arm_pairs / dt,
            }
        )
        print(rows[-1], flush=True)
    print()
    print(markdown_table(rows, list(rows[0])))


if __name__ == "__main__":
    main()
