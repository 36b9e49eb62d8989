"""Soundness of each validator against a brute-force minimum of g on every edge.

    python benchmarks/validator_soundness.py [--edges 1000] [--points 100001] [--worlds 3]
        [--rows 200] [--no-shgo] [--models constant geometric clearances noise dip]

Models: exact GPs on `--rows` pairs from three random worlds (5 boxes + 5 circles each), with the
constant prior mean, and with the geometric prior mean and split-conformal quantiles (swept
labels; its edges include `--edges // 4` that graze box corners, where d_geom has a kink), and
the scene-independent model (feature_map clearances, fitted in three other random worlds,
calibrated in a fourth; the same kinds of edges; with one noise and with noise geometric);
and a synthetic GP with one narrow dip (0.05 m lengthscale) whose edges pass close to the dip,
where sampling methods miss it. Truth: min of g on `--points` evenly spaced points per edge.
A false accept is an edge a validator accepts whose brute-force minimum is below c (the
model's c: the conformal quantile for the conformal models). "certified" is the compiled walk,
"certified, numpy walk" its numpy reference. Models with a variance bound (more than 128 pairs)
go through it, and a row "certified, exact variance everywhere" runs the walk without it.

The brute force runs in two passes to fit the machine: every edge on `--points // 10` points,
then on all `--points` every edge whose first-pass minimum is less than ten times the largest
change of g between neighbouring first-pass points above c. The others are valid at every
finer point too (their margin is ten times any step seen along them); the table counts how
many edges took the second pass.
"""

from __future__ import annotations

import argparse
import time
from functools import partial

import numpy as np
import torch
from common import (
    brute_min_g,
    corner_edges,
    markdown_table,
    random_edges,
    random_world,
    train_clearance_model,
    train_geometric_model,
    train_model,
)

from ccgp_torch.gp import GPPredictor, freeze
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.planning.validators import DenseValidator, ShgoValidator

DELTA = 0.05
MODELS = ["constant", "geometric", "clearances", "noise", "dip"]  # --models


def narrow_dip_model(count: int, seed: int):
    """A GP safe everywhere but a 5 cm-wide dip at (3.01, 3.0); edges passing near it."""
    grid = torch.stack(torch.meshgrid(*[torch.arange(0, 6.01, 0.5)] * 2, indexing="ij"), -1)
    x = torch.cat([grid.reshape(-1, 2), torch.tensor([[3.01, 3.0]])]).double()
    y = torch.full((len(x),), 2.0, dtype=torch.float64)
    y[-1] = -1.0
    predictor = GPPredictor.exact(x, y, torch.tensor([0.05, 0.05]), 1.0, 1e-4, 2.0)
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0, np.pi, count)
    direction = np.stack([np.cos(angle), np.sin(angle)], -1)
    normal = np.stack([-direction[:, 1], direction[:, 0]], -1)
    center = np.array([3.01, 3.0]) + rng.uniform(-0.25, 0.25, count)[:, None] * normal
    before, after = rng.uniform(0.3, 1.5, count), rng.uniform(0.3, 1.5, count)
    a = center - before[:, None] * direction
    b = center + after[:, None] * direction
    return predictor, a, b


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--edges", type=int, default=1000)
    parser.add_argument("--points", type=int, default=100_001)
    parser.add_argument("--dip-edges", type=int, default=200)
    parser.add_argument("--worlds", type=int, default=3, help="random worlds (0: the dip only)")
    parser.add_argument("--no-shgo", action="store_true", help="skip the two SHGO validators")
    parser.add_argument("--rows", type=int, default=200, help="training pairs of each model")
    parser.add_argument(
        "--models", nargs="+", choices=MODELS, default=MODELS, help="the models to test"
    )
    args = parser.parse_args()
    torch.manual_seed(0)
    cases = []
    for seed in range(args.worlds):
        world = random_world(5, 5, seed)
        if "constant" in args.models:
            model, _ = train_model(world, args.rows, seed=seed)
            predictor = freeze(model)
            c = predictor.threshold(DELTA)
            a, b = random_edges(world, predictor, args.edges, c, 2.83, seed=seed)
            cases.append((f"random world {seed}", predictor, a.numpy(), b.numpy()))
        for key, kind, train in (
            ("geometric", "geometric + conformal", train_geometric_model),
            ("clearances", "clearances (other worlds' model)", train_clearance_model),
            (
                "noise",
                "clearances, geometric noise",
                partial(train_clearance_model, noise="geometric"),
            ),
        ):
            if key not in args.models:
                continue
            predictor = train(world, args.rows, seed=seed)
            c = predictor.threshold(DELTA)
            count = args.edges - args.edges // 4
            a, b = random_edges(world, predictor, count, c, 2.83, seed=seed)
            a2, b2 = corner_edges(world, args.edges // 4, seed=seed)
            a, b = np.concatenate([a.numpy(), a2]), np.concatenate([b.numpy(), b2])
            cases.append((f"random world {seed}, {kind}", predictor, a, b))
    if "dip" in args.models:
        cases.append(("narrow dip", *narrow_dip_model(args.dip_edges, seed=0)))
    rows = []
    for name, predictor, a, b in cases:
        c = predictor.threshold(DELTA)
        t0 = time.perf_counter()
        a_t, b_t = torch.as_tensor(a), torch.as_tensor(b)
        coarse, step = (v.numpy() for v in brute_min_g(predictor, a_t, b_t, args.points // 10))
        near = coarse < c + 10 * step
        fine = coarse.copy()
        if near.any():
            fine[near] = brute_min_g(predictor, a_t[near], b_t[near], args.points)[0].numpy()
        truth = fine >= c
        print(
            f"{name}: brute force {time.perf_counter() - t0:.0f} s, {int(near.sum())} edges "
            f"on {args.points} points",
            flush=True,
        )
        validators = {
            "certified": CertifiedValidator(predictor, DELTA),
            "certified, numpy walk": CertifiedValidator(predictor, DELTA, compiled=False),
            "dense (2 cm)": DenseValidator(predictor, DELTA, spacing=0.02),
            "dense (10 cm)": DenseValidator(predictor, DELTA, spacing=0.10),
        }
        if predictor.bounds.kind is not None:
            validators["certified, exact variance everywhere"] = CertifiedValidator(
                predictor, DELTA, variance_bound=False
            )
        if not args.no_shgo:  # one g-evaluation per SHGO call: minutes per model
            validators["shgo (paper's call)"] = ShgoValidator(predictor, DELTA)
            validators["shgo n=10 Sobol"] = ShgoValidator(
                predictor, DELTA, n=10, sampling_method="sobol"
            )
        for vname, validator in validators.items():
            verdict = validator.check_edges(a, b)
            rows.append(
                {
                    "model": name,
                    "validator": vname,
                    "edges": len(a),
                    "truly valid": int(truth.sum()),
                    "second pass": int(near.sum()),
                    "false accepts": int((verdict & ~truth).sum()),
                    "false rejects": int((~verdict & truth).sum()),
                    "undecided": validator.stats.undecided,
                }
            )
    print()
    print(markdown_table(rows, list(rows[0])))


if __name__ == "__main__":
    main()
