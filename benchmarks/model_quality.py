"""How good is the model of d on data it has not seen: the paper's constant mean against the
geometric prior mean, Gaussian against split-conformal quantiles, on every shipped world.

    python benchmarks/model_quality.py [--worlds demo doorway ...] [--out model_quality.json]

Per world: the shipped collect and train configs (2000 pairs; the arms' as shipped) collect a
dataset with seed 0 and a fresh test collection with seed 1 (the same rollouts' distribution,
other paths); `run_train` fits each prior mean with `calibration: conformal` (its 20 % held-out
split calibrates). Reported on the test collection: NLL and RMSE of d, and for each delta the
fraction of test pairs with d < E[d] - q sqrt(V[d]) (the event the chance constraint bounds),
with the Gaussian q = sqrt(2) erfinv(1 - 2 delta) and with the conformal q(delta).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import torch
from common import markdown_table

from ccgp_torch.chance import threshold
from ccgp_torch.config import CollectConfig, TrainConfig, load_config
from ccgp_torch.data import read_dataset
from ccgp_torch.gp import load_checkpoint
from ccgp_torch.plan_execute import frozen_predictor
from ccgp_torch.robots import make_robot
from ccgp_torch.stages import load_world_for, run_collect, run_train

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
# name: (collect config, train config, world override or None)
WORLDS = {
    "demo": ("linear", "exact_rbf", None),
    "doorway": ("linear", "exact_rbf", "doorway"),
    "random10": ("random10", "random10", None),
    **{f"density{n}": ("random10", "random10", f"density{n}") for n in (10, 14, 18, 22, 26, 30)},
    "dubins random10": ("dubins", "dubins", None),
    "dubins indoor": ("dubins", "dubins", "indoor"),
    "arm3 shelf": ("arm3", "arm3_fk", None),
    "arm7 table": ("arm7", "arm7_fk", None),
}
MEANS = ("constant", "geometric")
DELTAS = (0.01, 0.05, 0.1)


def scores(predictor, x: torch.Tensor, d: torch.Tensor) -> dict[str, float]:
    mean, var = predictor.predict(x)
    err, std = mean - d, var.sqrt()
    row = {
        "nll": float((0.5 * (err.square() / var + torch.log(2 * math.pi * var))).mean()),
        "rmse": float(err.square().mean().sqrt()),
    }
    for delta in DELTAS:
        gauss = math.sqrt(2) * threshold(delta)
        conformal = math.sqrt(2) * predictor.threshold(delta)
        row[f"gauss {delta:g}"] = float((d < mean - gauss * std).double().mean())
        row[f"conformal {delta:g}"] = float((d < mean - conformal * std).double().mean())
    return row


def evaluate_world(name: str, root: Path, extra: list[str]) -> list[dict]:
    collect_name, train_name, world = WORLDS[name]
    world_set = [f"world=../worlds/{world}.yaml"] if world else []
    collect_path = CONFIGS / "collect" / f"{collect_name}.yaml"
    collect = load_config(CollectConfig, collect_path, world_set + extra)
    test = load_config(CollectConfig, collect_path, [*world_set, *extra, "seed=1"])
    run_collect(collect, root / "data")
    run_collect(test, root / "test")
    data = read_dataset(root / "test")
    rows = []
    for mean in MEANS:
        overrides = [*world_set, f"prior_mean={mean}", "calibration=conformal"]
        train = load_config(TrainConfig, CONFIGS / "train" / f"{train_name}.yaml", overrides)
        t0 = time.perf_counter()
        run_train(train, root / "data", root / mean)
        fit_s = time.perf_counter() - t0
        model, meta = load_checkpoint(root / mean)
        world_obj = load_world_for(collect.robot.kind, collect.world)
        predictor = frozen_predictor(root / mean, model, meta, world_obj, make_robot(collect.robot))
        hp = meta.hyperparameters
        rows.append(
            {
                "world": name,
                "prior mean": mean,
                **scores(predictor, data.inputs.double(), data.distances.double()),
                "lengthscale": min(hp.lengthscale),
                "noise": hp.noise,
                "train s": fit_s,
            }
        )
        print(markdown_table(rows[-1:], list(rows[-1])), flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--worlds", nargs="+", default=list(WORLDS), choices=list(WORLDS))
    parser.add_argument("--set", nargs="*", default=[], help="collect overrides, e.g. label=swept")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, name in enumerate(args.worlds):
            rows += evaluate_world(name, Path(tmp) / str(i), args.set)
    columns = ["world", "prior mean", "nll", "rmse"]
    columns += [f"{k} {d:g}" for d in DELTAS for k in ("gauss", "conformal")]
    columns += ["lengthscale", "noise"]
    print("\nTest NLL / RMSE (m) and the fraction of test pairs below E[d] - q sqrt(V):\n")
    print(markdown_table(rows, columns))
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
