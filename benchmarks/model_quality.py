"""How good is the model of d on data it has not seen: the paper's constant mean against the
geometric prior mean, Gaussian against split-conformal quantiles, on every shipped world.

    python benchmarks/model_quality.py [--worlds demo doorway ...] [--set seed=2] [--test-seed 1]
                                       [--test-pairs 20000] [--test-set pair_order=rollouts]
                                       [--calibration-pairs 8000] [--out model_quality.json]

Per world: the shipped collect and train configs collect a dataset with seed 0 and a fresh
test collection of 20,000 pairs (`--test-pairs`) with seed 1 (`--test-seed`; the same
rollouts' distribution, other paths; `--set` overrides both collections, `--test-set` the
test's alone); `run_train` fits each prior mean with `calibration:
conformal`. A config without `train_rows` (the paper's: 2000 pairs, 80 % fit) gets 8000 more
pairs and train_rows = 80 % of its samples, so every GP fits what it fits as shipped and 8000+
held-out pairs calibrate. Reported on the test collection: NLL and RMSE of d, and for each
delta the fraction of test pairs with d < E[d] - q sqrt(V[d]) (the event the chance constraint
bounds), with the Gaussian q = sqrt(2) erfinv(1 - 2 delta), the conformal q(delta) of all
held-out pairs, and that of the first 20 % of the fit's size (the split the configs held out
before train_rows: ~40 rollouts).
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
from ccgp_torch.gp.checkpoint import read_calibration
from ccgp_torch.gp.linalg import gaussian_nll
from ccgp_torch.gp.loading import frozen_predictor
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
CALIBRATION_PAIRS = 8000
TEST_PAIRS = 20_000


def coverage(predictor, mean, std, d, rollouts, name: str = "conformal") -> dict[str, float]:
    """The fraction of test pairs below E[d] - q sqrt(V) with the predictor's conformal q, and
    its standard error over the test's rollouts (pairs of one rollout are not independent)."""
    row = {}
    _, group = torch.unique(rollouts, return_inverse=True)
    for delta in DELTAS:
        below = (d < mean - math.sqrt(2) * predictor.threshold(delta) * std).double()
        p = float(below.mean())
        per_rollout = torch.zeros(int(group.max()) + 1, dtype=torch.float64)
        per_rollout.index_add_(0, group, below - p)
        row[f"{name} {delta:g}"] = p
        row[f"{name} se {delta:g}"] = float(per_rollout.square().sum().sqrt()) / len(d)
    return row


def evaluate_world(
    name: str,
    root: Path,
    extra: list[str],
    test_seed: int = 1,
    calibration_pairs: int = CALIBRATION_PAIRS,
    test_pairs: int = TEST_PAIRS,
    test_extra: list[str] = (),
) -> list[dict]:
    collect_name, train_name, world = WORLDS[name]
    world_set = [f"world=../worlds/{world}.yaml"] if world else []
    collect_path = CONFIGS / "collect" / f"{collect_name}.yaml"
    train_path = CONFIGS / "train" / f"{train_name}.yaml"
    collect = load_config(CollectConfig, collect_path, world_set + extra)
    fit_rows = load_config(TrainConfig, train_path, world_set).train_rows
    sizes = []
    if fit_rows is None:  # as shipped, plus pairs to calibrate with
        fit_rows = round(0.8 * collect.samples)
        sizes = [f"samples={collect.samples + calibration_pairs}"]
        collect = load_config(CollectConfig, collect_path, world_set + extra + sizes)
    test = load_config(
        CollectConfig,
        collect_path,
        [*world_set, *extra, *test_extra, f"seed={test_seed}", f"samples={test_pairs}"],
    )
    run_collect(collect, root / "data")
    run_collect(test, root / "test")
    data = read_dataset(root / "test")
    x, d = data.inputs.double(), data.distances.double()
    small = round(fit_rows / 4)  # 20 % of the pairs collected before train_rows
    rows = []
    for mean in MEANS:
        overrides = [*world_set, f"prior_mean={mean}", "calibration=conformal"]
        if mean != "geometric":  # a noise that follows d_geom needs the geometric mean
            overrides.append("noise=constant")
        overrides.append(f"train_rows={fit_rows}")
        train = load_config(TrainConfig, train_path, overrides)
        t0 = time.perf_counter()
        run_train(train, root / "data", root / mean)
        fit_s = time.perf_counter() - t0
        model, meta = load_checkpoint(root / mean)
        world_obj = load_world_for(collect.robot.kind, collect.world)
        predictor = frozen_predictor(root / mean, model, meta, world_obj, make_robot(collect.robot))
        predicted, var = predictor.predict(x)
        std = var.sqrt()
        row = {
            "world": name,
            "prior mean": mean,
            "fit pairs": meta.num_train,
            "calibration pairs": len(predictor.calibration.scores),
            "nll": gaussian_nll(predicted, var, d),
            "rmse": float((predicted - d).square().mean().sqrt()),
        }
        for delta in DELTAS:
            gauss = math.sqrt(2) * threshold(delta)
            row[f"gauss {delta:g}"] = float((d < predicted - gauss * std).double().mean())
        row |= coverage(predictor, predicted, std, d, data.rollouts)
        held = read_calibration(root / mean)  # the first held-out rollouts: the old split
        predictor.calibrate(held.inputs[:small].double(), held.targets[:small].double())
        row |= coverage(predictor, predicted, std, d, data.rollouts, f"split {small}")
        hp = meta.hyperparameters
        row |= {"lengthscale": min(hp.lengthscale), "noise": hp.noise, "train s": fit_s}
        rows.append(row)
        print(markdown_table(rows[-1:], list(rows[-1])), flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--worlds", nargs="+", default=list(WORLDS), choices=list(WORLDS))
    parser.add_argument("--set", nargs="*", default=[], help="collect overrides, e.g. label=swept")
    parser.add_argument("--test-seed", type=int, default=1, help="the test collection's seed")
    parser.add_argument("--test-pairs", type=int, default=TEST_PAIRS, help="test collection size")
    parser.add_argument("--test-set", nargs="*", default=[], help="the test collection's alone")
    parser.add_argument(
        "--calibration-pairs",
        type=int,
        default=CALIBRATION_PAIRS,
        help="pairs collected beyond a paper config's samples to calibrate with",
    )
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, name in enumerate(args.worlds):
            rows += evaluate_world(
                name,
                Path(tmp) / str(i),
                args.set,
                args.test_seed,
                args.calibration_pairs,
                args.test_pairs,
                args.test_set,
            )
    columns = ["world", "prior mean", "fit pairs", "calibration pairs", "nll", "rmse"]
    columns += [k for k in rows[0] if k.split()[-1] in {f"{d:g}" for d in DELTAS}]
    columns += ["lengthscale", "noise"]
    print("\nTest NLL / RMSE (m) and the fraction of test pairs below E[d] - q sqrt(V):\n")
    print(markdown_table(rows, columns))
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
