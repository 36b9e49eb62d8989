"""Edge-evaluation speed of each validator on the same models and the same edges.

    python benchmarks/edge_eval.py [--edges 200] [--heavy-edges 40] [--paper-stack]

Models: exact GPs with n = 100, 500 and 2000 pairs collected in the demo world. Edges: a valid
start and a random end up to 2.83 m away (OMPL's default RRT range in a 10 x 10 world), the
same edges for every validator. Each edge is timed alone through `check_edge`, as OMPL calls
it, with one thread as the planner runs. "certified" is the compiled walk (compiled_walk.py),
"numpy walk" its numpy reference; both bound the variance (subsets of the pairs for n > 512,
the factor's first directions for n > 128) and compute the exact variance only where the bounds
do not decide; "exact variance everywhere" is the numpy walk without the bound. The sparse
planning model (`inducing: 256` in a plan config) is a different model, frozen from the same
exact GP; its speed-up is against the exact model's paper call. "shgo (paper's call)" is the
paper's edge check as its code calls it (rrt_motion_val.py: shgo(G, bounds=[(0, 1)], iters=10),
SciPy's default simplicial sampling); "shgo n=10 Sobol" is a heavier search of the same
minimum, timed on the first `--heavy-edges` edges. `--paper-stack` adds the paper's stack:
GPy's GPRegression.predict inside that same shgo call, with the same hyperparameters and data
(`pip install -e .[paper]`). `--scene-model DIR` times a model of a scene set (section 12 of
docs/results.md: clearance features, geometric mean and noise) in the demo world instead,
compiled walk against numpy walk on the same edges:

    python benchmarks/edge_eval.py --scene-model runs/scenes/model
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import torch
from common import DEMO_WORLD, demo_world, markdown_table, random_edges, train_model
from scipy.optimize import shgo

from ccgp_torch.chance import threshold
from ccgp_torch.config import PlanConfig, load_config
from ccgp_torch.gp import freeze
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.parallel import intra_op_threads
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.planning.validators import DenseValidator, ShgoValidator
from ccgp_torch.robots import make_robot

DELTA = 0.05
PLAN_CONFIG = DEMO_WORLD.parents[1] / "plan" / "ccgp_rrt.yaml"
SPARSE = 256
PAPER = "shgo (paper's call)"


def time_edges(check, a: torch.Tensor, b: torch.Tensor) -> np.ndarray:
    """Seconds of each check, with one torch and BLAS thread, as the planner runs them
    (PlanConfig.threads)."""
    times = []
    with intra_op_threads(1):
        for ai, bi in zip(a, b, strict=True):
            t0 = time.perf_counter()
            check(ai, bi)
            times.append(time.perf_counter() - t0)
    return np.array(times)


def paper_stack_checker(model, delta: float):
    """GPy GPRegression + the paper's shgo(iters=10) on g, one GPy predict per call."""
    import GPy

    hp = model.hyperparameters()
    x = model.train_inputs[0].numpy()
    y = model.train_targets.numpy()[:, None] - hp["mean"]
    kern = GPy.kern.RBF(
        x.shape[1], variance=hp["outputscale"], lengthscale=hp["lengthscale"], ARD=True
    )
    gp = GPy.models.GPRegression(x, y, kern, noise_var=hp["noise"])
    c = threshold(delta)

    def check(a: torch.Tensor, b: torch.Tensor) -> bool:
        a, b = a.numpy(), b.numpy()

        def g(t: np.ndarray) -> float:
            mean, var = gp.predict((a + t[0] * (b - a))[None])  # var includes the noise
            return float((mean[0, 0] + hp["mean"]) / math.sqrt(2 * var[0, 0]))

        res = shgo(g, [(0.0, 1.0)], iters=10)
        return bool(res.success and res.fun > c)

    return check


def scene_model_rows(checkpoint: str, world, count: int) -> list[dict]:
    """The scene set's model in `world` (its plan config's robot): compiled and numpy walk on
    the same edges, each edge timed alone, the two alternated in rounds of 20 edges (so that a
    change of the machine's load falls on both)."""
    config = load_config(PlanConfig, PLAN_CONFIG)  # the demo's: its world and robot
    predictor = load_predictor(checkpoint, config, world, make_robot(config.robot))
    a, b = random_edges(world, predictor, count, predictor.threshold(DELTA), 2.83, seed=2)
    validators = {
        "certified (compiled walk)": CertifiedValidator(predictor, DELTA),
        "certified, numpy walk": CertifiedValidator(predictor, DELTA, compiled=False),
    }
    times: dict[str, list[np.ndarray]] = {name: [] for name in validators}
    for start in range(0, count, 20):
        block = slice(start, start + 20)
        for name, v in validators.items():
            times[name].append(time_edges(v.check_edge, a[block], b[block]))
    verdicts = [v.check_edges(a.numpy(), b.numpy()) for v in validators.values()]
    assert (verdicts[0] == verdicts[1]).all(), "the two walks disagree"
    return [
        {
            "model": checkpoint,
            "validator": name,
            "edges": count,
            "median ms": 1e3 * float(np.median(np.concatenate(times[name]))),
            "p95 ms": 1e3 * float(np.percentile(np.concatenate(times[name]), 95)),
            "g-evals / edge": validators[name].stats.evaluations / (2 * count),
        }
        for name in validators
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--edges", type=int, default=200)
    parser.add_argument("--heavy-edges", type=int, default=40, help="edges of shgo n=10 Sobol")
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 500, 2000])
    parser.add_argument("--paper-stack", action="store_true")
    parser.add_argument("--scene-model", help="a scene set's checkpoint, timed in the demo world")
    args = parser.parse_args()
    torch.manual_seed(0)
    world = demo_world()
    c = threshold(DELTA)
    if args.scene_model:
        scene_rows = scene_model_rows(args.scene_model, world, args.edges)
        print(markdown_table(scene_rows, list(scene_rows[0])))
        return
    rows = []
    for n in args.sizes:
        model, _ = train_model(world, n, seed=1)
        predictor = freeze(model)
        a, b = random_edges(world, predictor, args.edges, c, 2.83, seed=2)
        exact_variance = CertifiedValidator(predictor, DELTA, compiled=False, variance_bound=False)
        validators = {
            "certified": CertifiedValidator(predictor, DELTA),
            "certified, numpy walk": CertifiedValidator(predictor, DELTA, compiled=False),
            "certified, numpy walk, exact variance everywhere": exact_variance,
            "dense (2 cm)": DenseValidator(predictor, DELTA, spacing=0.02),
            PAPER: ShgoValidator(predictor, DELTA),
            "shgo n=10 Sobol": ShgoValidator(predictor, DELTA, n=10, sampling_method="sobol"),
        }
        if n > SPARSE:  # the sparse planning model of `inducing: 256` (another model)
            sparse = freeze(model, inducing=SPARSE)
            name = f"certified, sparse planning model (M = {SPARSE})"
            validators[name] = CertifiedValidator(sparse, DELTA)
            validators[name + ", numpy walk"] = CertifiedValidator(sparse, DELTA, compiled=False)
        results = {}
        for name, v in validators.items():
            k = args.heavy_edges if name == "shgo n=10 Sobol" else args.edges
            times = time_edges(v.check_edge, a[:k], b[:k])
            results[name] = (times, v.stats.evaluations / k)
        if args.paper_stack:
            results["paper stack (GPy + shgo)"] = (
                time_edges(paper_stack_checker(model, DELTA), a, b),
                "—",  # GPy's calls are not counted
            )
        shgo_median = np.median(results[PAPER][0])
        for name, (times, evals) in results.items():
            rows.append(
                {
                    "n": n,
                    "validator": name,
                    "edges": len(times),
                    "median ms": 1e3 * float(np.median(times)),
                    "p95 ms": 1e3 * float(np.percentile(times, 95)),
                    "g-evals / edge": evals,
                    "speed-up vs paper's call": float(shgo_median / np.median(times)),
                }
            )
        print(f"n = {n} done", flush=True)
    print()
    print(markdown_table(rows, list(rows[0])))


if __name__ == "__main__":
    main()
