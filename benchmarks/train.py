"""GP training: wall time and held-out RMSE / NLL of exact, SGPR and SVGP fits on real data.

    python benchmarks/train.py [--cases exact:2000 sgpr:10000:100 svgp:1000000:256 ...]

Data: noisy rollouts of the linear robot in configs/worlds/random10.yaml (the collect stage's
`collect_pairs`), with 2000 held-out pairs drawn from the same rollouts. Case syntax:
`exact:N`, `exact_lbfgs:N`, `sgpr:N:M`, `svgp:N:M` (N training pairs, M inducing points).
Iterations: exact and SGPR 100 Adam steps (lr 0.1); exact_lbfgs at most 30 L-BFGS steps (strong
Wolfe line search); SVGP `--svgp-steps` minibatch steps of 1024 (lr 0.02). The issue's
CPU targets: exact n = 2000 under 10 s, SGPR on 10^5 under 60 s, SVGP on 10^6 under 10 min.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import torch
from common import markdown_table

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import LinearRobotConfig
from ccgp_torch.gp import GPPredictor, fit_exact_gp, fit_sgpr, fit_svgp, freeze
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import load_world

WORLD = Path(__file__).resolve().parents[1] / "configs" / "worlds" / "random10.yaml"
DEFAULT_CASES = [
    "exact:2000",
    "exact_lbfgs:2000",
    "exact_lbfgs:5000",
    "sgpr:10000:100",
    "sgpr:10000:500",
    "sgpr:100000:100",
    "sgpr:100000:500",
    "svgp:1000000:256",
]
HELD_OUT = 2000


def held_out_scores(predictor: GPPredictor, x: torch.Tensor, y: torch.Tensor) -> tuple:
    mean, var = predictor.predict(x)
    err = mean - y
    nll = 0.5 * (err.square() / var + torch.log(2 * math.pi * var))
    return float(err.square().mean().sqrt()), float(nll.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", nargs="+", default=DEFAULT_CASES)
    parser.add_argument("--svgp-steps", type=int, default=3000)
    args = parser.parse_args()
    cases = [c.split(":") for c in args.cases]
    largest = max(int(c[1]) for c in cases)
    world = load_world(WORLD)
    t0 = time.perf_counter()
    x, d = collect_pairs(
        make_robot(LinearRobotConfig()), world, largest + HELD_OUT, 0, "estimate", 2.0, 0.5, 1000
    )
    print(f"collected {len(d)} pairs in {time.perf_counter() - t0:.1f} s", flush=True)
    x_test, d_test = x[-HELD_OUT:], d[-HELD_OUT:]
    rows = []
    for case in cases:
        kind, n = case[0], int(case[1])
        m = int(case[2]) if len(case) > 2 else None
        xs, ds = x[:n], d[:n]
        t0 = time.perf_counter()
        if kind == "exact":
            model, _ = fit_exact_gp(xs, ds, 100, 0.1, progress=False)
        elif kind == "exact_lbfgs":
            model, _ = fit_exact_gp(xs, ds, 30, 0.5, progress=False, optimizer="lbfgs")
        elif kind == "sgpr":
            model, _ = fit_sgpr(xs, ds, m, 100, 0.1, progress=False)
        else:
            model, _ = fit_svgp(xs, ds, m, args.svgp_steps, 0.02, 1024, progress=False)
        fit_s = time.perf_counter() - t0
        rmse, nll = held_out_scores(freeze(model), x_test, d_test)
        rows.append(
            {
                "model": kind,
                "train pairs": n,
                "inducing": m or "—",
                "fit s": fit_s,
                "held-out RMSE m": rmse,
                "held-out NLL": nll,
            }
        )
        print(rows[-1], flush=True)
    print()
    print(markdown_table(rows, list(rows[0])))


if __name__ == "__main__":
    main()
