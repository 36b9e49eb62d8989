"""Does one planar model plan in worlds it never saw? The scene-independent model (feature_map:
clearances, fitted to a scene set) against a model per world, on unseen random worlds.

    python benchmarks/transfer.py [--test-worlds 20] [--test-pairs 10000] [--density]
                                  [--collect-set scenes=10] [--train-set holdout_fraction=0.2]
                                  [--out transfer.json]

Shared: configs/collect/scenes.yaml and configs/train/scenes.yaml as shipped (`--collect-set`
and `--train-set` override them). Per world: the shipped planar configs
(configs/collect/linear.yaml: swept_noise labels, 9600 pairs; configs/train/exact_rbf.yaml:
geometric mean, 1600 pairs fit, 8000 calibrate) in each test world: random worlds of the
scene set's generator (configs/worlds/scenes.yaml) with seeds 2000-2019. Both are tested on a
fresh collection of 10,000 pairs in each test world (collect seed 1): NLL of d (all pairs,
and those within 0.5 m of an obstacle) and, for each delta, the fraction of test pairs below
E[d] - q(delta) sqrt(V[d]) with the model's conformal q, over all of them and over those
within 0.5 m (at delta = 0.3 and 1 %). `--density`: the test worlds are Table I's six
(configs/worlds/density10.yaml ... density30.yaml) instead.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import torch
import yaml
from common import markdown_table
from model_quality import DELTAS, coverage

from ccgp_torch.config import CollectConfig, TrainConfig, WorldConfig, load_config
from ccgp_torch.data import read_dataset
from ccgp_torch.gp import load_checkpoint
from ccgp_torch.gp.linalg import gaussian_nll
from ccgp_torch.gp.loading import frozen_predictor
from ccgp_torch.robots import make_robot
from ccgp_torch.scenes import scene_configs
from ccgp_torch.stages import run_collect, run_train
from ccgp_torch.worlds import World

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
NEAR = 0.5  # m: "near an obstacle" for the NLL and coverage near contact
NEAR_DELTAS = (0.003, 0.01)
DENSITY_WORLDS = tuple(CONFIGS / "worlds" / f"density{n}.yaml" for n in range(10, 31, 4))
TEST_SEED = 2000  # the first test world's seed (the scene set's are 1000 and up)


def world_file(directory: Path, config: WorldConfig) -> Path:
    """`config` as a world YAML file (the per-world stages read one)."""
    path = directory / f"world-{config.random.seed}.yaml"
    path.write_text(yaml.safe_dump(config.model_dump(mode="json")))
    return path


def evaluate(name: str, model_dir: Path, world: World, test: Path) -> dict[str, float | str]:
    """NLL and conformal coverage of the checkpoint in `world` on the test collection."""
    collect = load_config(CollectConfig, CONFIGS / "collect" / "linear.yaml")
    model, meta = load_checkpoint(model_dir)
    predictor = frozen_predictor(model_dir, model, meta, world, make_robot(collect.robot))
    data = read_dataset(test)
    x, d = data.inputs.double(), data.distances.double()
    mean, var = predictor.predict(x)
    near = torch.as_tensor(world.signed_distance(x.numpy())) < NEAR
    row: dict[str, float | str] = {
        "model": name,
        "nll": gaussian_nll(mean, var, d),
        f"nll < {NEAR} m": gaussian_nll(mean[near], var[near], d[near]),
    }
    for delta in NEAR_DELTAS:
        bound = mean - math.sqrt(2) * predictor.threshold(delta) * var.sqrt()
        row[f"below {delta:g} < {NEAR} m"] = float((d < bound)[near].double().mean())
    return row | coverage(predictor, mean, var.sqrt(), d, data.rollouts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--collect-set", nargs="*", default=[], help="scene set overrides")
    parser.add_argument("--train-set", nargs="*", default=[], help="shared model overrides")
    parser.add_argument("--test-worlds", type=int, default=20)
    parser.add_argument("--test-pairs", type=int, default=10_000)
    parser.add_argument("--density", action="store_true", help="test in Table I's worlds")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        t0 = time.perf_counter()
        collect = load_config(CollectConfig, CONFIGS / "collect" / "scenes.yaml", args.collect_set)
        run_collect(collect, root / "scenes")
        train = load_config(TrainConfig, CONFIGS / "train" / "scenes.yaml", args.train_set)
        run_train(train, root / "scenes", root / "shared")
        shared_s = time.perf_counter() - t0
        print(f"shared model: collected and fitted in {shared_s:.0f} s", flush=True)
        generator = load_config(WorldConfig, collect.world)
        first = generator.model_copy(
            update={"random": generator.random.model_copy(update={"seed": TEST_SEED})}
        )
        if args.density:
            tests = [(p.stem, p, load_config(WorldConfig, p)) for p in DENSITY_WORLDS]
        else:
            tests = [
                (c.random.seed, world_file(root, c), c)
                for c in scene_configs(first, args.test_worlds, collect.world)
            ]
        for seed, path, config in tests:
            world = World.from_config(config)
            own = root / f"own-{seed}"
            t1 = time.perf_counter()
            run_collect(
                load_config(CollectConfig, CONFIGS / "collect" / "linear.yaml", [f"world={path}"]),
                own / "data",
            )
            run_train(
                load_config(TrainConfig, CONFIGS / "train" / "exact_rbf.yaml", [f"world={path}"]),
                own / "data",
                own / "model",
            )
            own_s = time.perf_counter() - t1
            test = [f"world={path}", "seed=1", f"samples={args.test_pairs}"]
            run_collect(
                load_config(CollectConfig, CONFIGS / "collect" / "linear.yaml", test), own / "test"
            )
            for name, model_dir in (("per world", own / "model"), ("shared", root / "shared")):
                row = {"world seed": seed} | evaluate(name, model_dir, world, own / "test")
                rows.append(row | {"collect + fit s": own_s if name == "per world" else 0.0})
            print(markdown_table(rows[-2:], list(rows[-1])), flush=True)
    columns = ["world seed", "model", "nll", f"nll < {NEAR} m"]
    columns += [f"conformal {d:g}" for d in DELTAS]
    columns += [f"below {d:g} < {NEAR} m" for d in NEAR_DELTAS]
    print("\nPer test world:\n")
    print(markdown_table(rows, columns))
    summary = []
    for name in ("per world", "shared"):
        mine = [r for r in rows if r["model"] == name]
        line = {"model": name, "worlds": len(mine)}
        near = (f"below {d:g} < {NEAR} m" for d in NEAR_DELTAS)
        for key in ("nll", f"nll < {NEAR} m", *(f"conformal {d:g}" for d in DELTAS), *near):
            line[f"mean {key}"] = sum(r[key] for r in mine) / len(mine)
        for d in DELTAS:
            line[f"worst {d:g}"] = max(r[f"conformal {d:g}"] for r in mine)
        summary.append(line)
    print("\nMean over the test worlds (coverage: the fraction below the bound; nominal delta):\n")
    print(markdown_table(summary, list(summary[0])))
    print(
        f"\nshared model's collection + fit: {shared_s:.0f} s, once; per world: "
        f"{sum(r['collect + fit s'] for r in rows) / max(len(rows) // 2, 1):.0f} s each"
    )
    if args.out:
        args.out.write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))


if __name__ == "__main__":
    main()
