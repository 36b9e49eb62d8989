"""CPU against CUDA: the same fits and predictions on both, their differences and timings.

    python benchmarks/gpu_check.py [--device cuda] [--rows 2000] [--edges 2000]

Fits an exact GP and an SGPR (m = 256) from the same data and start on the CPU and on
`--device`, then compares hyperparameters, predictions on 10^5 states and certified-validator
verdicts on random edges, and times each. `--device cpu` runs the comparison CPU against CPU
(a dry run for machines without a GPU). Exit status 1 if the devices disagree beyond
tolerance (predictions 1e-6 m, verdicts on more than 0.5 % of edges: an edge within round-off
of the threshold may flip).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import torch
from common import markdown_table

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import LinearRobotConfig
from ccgp_torch.gp import fit_exact_gp, fit_sgpr, freeze
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import load_world
from train import WORLD


def timed(fn):
    if torch.cuda.is_available():
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    out = fn()
    if torch.cuda.is_available():
        torch.cuda.synchronize()
    return out, time.perf_counter() - t0


def run(device: str, x, d, queries, edges) -> dict:
    xs, ds = x.to(device), d.to(device)
    out = {}
    for name, fit in (
        ("exact", lambda: fit_exact_gp(xs, ds, 100, 0.1, progress=False)),
        ("sgpr", lambda: fit_sgpr(xs, ds, 256, 100, 0.1, progress=False)),
    ):
        torch.manual_seed(0)
        (model, _), fit_s = timed(fit)
        predictor = freeze(model)
        (mean, var), predict_s = timed(lambda p=predictor: p.predict(queries.to(device)))
        validator = CertifiedValidator(predictor, delta=0.05)
        verdict, edge_s = timed(lambda v=validator: v.check_edges(*edges))
        out[name] = {
            "hyper": model.hyperparameters(),
            "mean": mean.cpu(),
            "var": var.cpu(),
            "verdict": verdict,
            "fit s": fit_s,
            "predict 1e5 s": predict_s,
            "edges ms": 1e3 * edge_s / len(verdict),
        }
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--device", default="cuda")
    parser.add_argument("--rows", type=int, default=2000)
    parser.add_argument("--edges", type=int, default=2000)
    args = parser.parse_args()
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        print("CUDA is not available here; run with --device cpu for a dry run", file=sys.stderr)
        return 2
    world = load_world(WORLD)
    x, d = collect_pairs(
        make_robot(LinearRobotConfig()), world, args.rows, 0, "estimate", 2.0, 0.5, 100
    )
    queries = torch.rand(100_000, 2, generator=torch.Generator().manual_seed(1), dtype=x.dtype)
    queries = queries * 12 - 1
    rng = np.random.default_rng(2)
    a = rng.uniform(world.bounds[:, 0], world.bounds[:, 1], (args.edges, 2))
    b = np.clip(a + rng.uniform(-1.5, 1.5, a.shape), world.bounds[:, 0], world.bounds[:, 1])
    edges = (a, b)
    cpu, other = run("cpu", x, d, queries, edges), run(args.device, x, d, queries, edges)
    rows, ok = [], True
    for name in cpu:
        c, o = cpu[name], other[name]
        mean_gap = float((c["mean"] - o["mean"]).abs().max())
        var_gap = float((c["var"] - o["var"]).abs().max())
        flips = float(np.mean(c["verdict"] != o["verdict"]))
        ok &= mean_gap < 1e-6 and var_gap < 1e-6 and flips <= 0.005
        timings = ("fit s", "predict 1e5 s", "edges ms")
        rows.append({"model": name, "device": "cpu", **{k: c[k] for k in timings}})
        gaps = {"max mean gap": mean_gap, "max var gap": var_gap, "verdict flips": flips}
        rows.append({"model": name, "device": args.device, **{k: o[k] for k in timings}, **gaps})
    print(markdown_table(rows, ["model", "device", *timings, *gaps]))
    print("agree" if ok else "DISAGREE")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
