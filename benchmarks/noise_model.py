"""Does a noise that follows d_geom pay in scenes the model never saw? A robot's shared model
fitted both ways (train's `noise: constant` and `noise: geometric`), tested on fresh
collections in unseen scenes: NLL of d over all test pairs and near a surface, and the
conformal coverage (the fraction of test pairs below E[d] - q sqrt(V), nominal delta) in bands
of d_geom, where a noise that is wrong near contact shows.

    python benchmarks/noise_model.py planar [--test-worlds 5] [--test-pairs 10000]
    python benchmarks/noise_model.py panda --mbm runs/mbm_shared_arm7 [--test-problems 5]
                                     [--motion-noise 1e-3] [--observation-noise 1e-4]
                                     [--train-set noise_floor=1e-6] [--out noise_model.json]

`--train-set`: overrides of both models' train config (from the repository root).

planar: the shipped scene model's configs (configs/collect/scenes.yaml's 30 scenes, collected
into runs/scenes/data when absent; configs/train/scenes.yaml), tested in random worlds of the
scene set's generator with seeds 2000 and up (configs/collect/linear.yaml, collect seed 1).
panda: configs/train/panda_fk.yaml fitted on 2000 pairs of problems 1-10 of table_pick, box
and bookshelf_small and calibrated on problems 11-20 (the collections benchmarks/mbm_shared.py
keeps in `--mbm`, at the same noise), tested on problems 21 and up of each family, collected
here (configs/collect/panda.yaml, 1500 swept pairs).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from common import markdown_table
from mbm import collect_problem, noisy_panda
from transfer import TEST_SEED, world_file

from ccgp_torch import stages
from ccgp_torch.config import CollectConfig, TrainConfig, WorldConfig, load_config
from ccgp_torch.data import read_dataset
from ccgp_torch.gp import load_checkpoint
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.gp.loading import frozen_predictor
from ccgp_torch.mbm import cache_dir, problems
from ccgp_torch.robots import make_robot
from ccgp_torch.scenes import scene_configs
from ccgp_torch.stages import load_world_for
from ccgp_torch.worlds import World

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
DELTAS = (0.01, 0.05, 0.1)
FAMILIES = ("table_pick", "box", "bookshelf_small")
# Bands of d_geom (m), and what "near a surface" is, per robot.
BANDS = {"planar": (0.0, 0.25, 0.5, 1.0), "panda": (0.0, 0.005, 0.01, 0.025, 0.05)}
NEAR = {"planar": 0.5, "panda": 0.05}


def tally(predictor, x: torch.Tensor, d: torch.Tensor, d_geom: np.ndarray, bands) -> dict:
    """Per-pair NLL terms and, per delta, the pairs below the conformal bound, with each
    pair's band of d_geom (its (n,) values at x; the index into `bands`' intervals, 0: in
    collision at the state)."""
    mean, var = predictor.predict(x)
    nll = 0.5 * torch.log(2 * math.pi * var) + (d - mean).square() / (2 * var)
    below = {
        delta: (d < mean - math.sqrt(2) * predictor.threshold(delta) * var.sqrt()).numpy()
        for delta in DELTAS
    }
    band = np.searchsorted(np.asarray(bands), d_geom, side="right")
    return {"nll": nll.numpy(), "below": below, "band": band, "d_geom": d_geom}


def summarise(name: str, parts: list[dict], kind: str) -> dict:
    """One row: NLL overall and near a surface, coverage overall and per band (pooled)."""
    nll = np.concatenate([p["nll"] for p in parts])
    band = np.concatenate([p["band"] for p in parts])
    near = np.concatenate([p["d_geom"] for p in parts]) < NEAR[kind]
    row: dict = {"noise": name, "pairs": len(nll), "nll": float(nll.mean())}
    row[f"nll < {NEAR[kind]} m"] = float(nll[near].mean())
    bands = BANDS[kind]
    edges = ("< 0", *(f"{bands[i]:g}-{bands[i + 1]:g}" for i in range(len(bands) - 1)))
    edges = (*edges, f">= {bands[-1]:g}")
    for delta in DELTAS:
        below = np.concatenate([p["below"][delta] for p in parts])
        row[f"{delta:g} all"] = float(below.mean())
        for i, label in enumerate(edges):
            inside = band == i
            row[f"{delta:g} {label}"] = float(below[inside].mean()) if inside.any() else None
    row["pairs per band"] = [int((band == i).sum()) for i in range(len(edges))]
    return row


def planar(args, root: Path) -> list[dict]:
    data = Path("runs") / "scenes" / "data"
    collect = load_config(CollectConfig, CONFIGS / "collect" / "scenes.yaml")
    if not (data / "meta.json").exists():
        stages.run_collect(collect, data)
    models = {}
    for noise in ("constant", "geometric"):
        changes = [f"noise={noise}", *args.train_set]
        train = load_config(TrainConfig, CONFIGS / "train" / "scenes.yaml", changes)
        stages.run_train(train, data, root / noise)
        models[noise] = load_checkpoint(root / noise)
    robot = make_robot(load_config(CollectConfig, CONFIGS / "collect" / "linear.yaml").robot)
    generator = load_config(WorldConfig, collect.world)
    first = generator.model_copy(
        update={"random": generator.random.model_copy(update={"seed": TEST_SEED})}
    )
    parts: dict[str, list] = {noise: [] for noise in models}
    for config in scene_configs(first, args.test_worlds, collect.world):
        path, world = world_file(root, config), World.from_config(config)
        test = [f"world={path}", "seed=1", f"samples={args.test_pairs}"]
        out = root / f"test-{config.random.seed}"
        stages.run_collect(
            load_config(CollectConfig, CONFIGS / "collect" / "linear.yaml", test), out
        )
        data_set = read_dataset(out)
        x, d = data_set.inputs.double(), data_set.distances.double()
        d_geom = GeometricMean(robot, world)(x).numpy()  # once for both models
        for noise, (model, meta) in models.items():
            predictor = frozen_predictor(root / noise, model, meta, world, robot)
            parts[noise].append(tally(predictor, x, d, d_geom, BANDS["planar"]))
    return [summarise(noise, parts[noise], "planar") for noise in models]


def panda(args, root: Path) -> list[dict]:
    fit, held = [], []
    for family in FAMILIES:
        for index in range(1, 21):
            (fit if index <= 10 else held).append(args.mbm / family / f"{index:04d}" / "data")
    models = {}
    for noise in ("constant", "geometric"):
        train = load_config(
            TrainConfig,
            CONFIGS / "train" / "panda_fk.yaml",
            [
                f"noise={noise}",
                "holdout_fraction=0.5",
                "holdout_scenes=last",
                "train_rows=2000",
                *args.train_set,
            ],
        )
        stages.run_train(train, fit + held, root / noise)
        models[noise] = load_checkpoint(root / noise)
    noise_fields = {"motion_noise": args.motion_noise, "observation_noise": args.observation_noise}
    robot = make_robot(noisy_panda(noise_fields))
    parts: dict[str, list] = {noise: [] for noise in models}
    for family in FAMILIES:
        for problem in problems(family, 20 + args.test_problems, cache_dir())[20:]:
            out = root / family / f"{problem.index:04d}"
            collect, _ = collect_problem(problem, out, 1500, noise_fields)
            scene = load_world_for("arm", collect.world)
            data_set = read_dataset(out / "data")
            x, d = data_set.inputs.double(), data_set.distances.double()
            d_geom = GeometricMean(robot, scene)(x).numpy()  # once for both models (fcl)
            for noise, (model, meta) in models.items():
                predictor = frozen_predictor(root / noise, model, meta, scene, robot)
                parts[noise].append(tally(predictor, x, d, d_geom, BANDS["panda"]))
    return [summarise(noise, parts[noise], "panda") for noise in models]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("robot", choices=["planar", "panda"])
    parser.add_argument("--test-worlds", type=int, default=5)
    parser.add_argument("--test-pairs", type=int, default=10_000)
    parser.add_argument("--mbm", type=Path, default=Path("runs") / "mbm_shared_arm7")
    parser.add_argument("--test-problems", type=int, default=5)
    parser.add_argument("--motion-noise", type=float, default=1e-3)
    parser.add_argument("--observation-noise", type=float, default=1e-4)
    parser.add_argument("--train-set", nargs="*", default=[], help="both models' overrides")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    began = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        rows = (planar if args.robot == "planar" else panda)(args, Path(tmp))
    for delta in DELTAS:
        columns = ["noise"] + [k for k in rows[0] if k.startswith(f"{delta:g} ")]
        print(f"\nCoverage at delta = {delta:g} (fraction of test pairs below the bound):\n")
        print(markdown_table(rows, columns))
    print("\n" + markdown_table(rows, ["noise", "pairs", "nll", f"nll < {NEAR[args.robot]} m"]))
    wall = time.perf_counter() - began
    print(f"pairs per band: {rows[0]['pairs per band']}; wall time {wall:.0f} s")
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
