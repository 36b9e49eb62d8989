"""How tight and how sound is the path risk bound, per probability model, on a finished sweep.

    python benchmarks/risk_bound.py runs/linear_risk [--setup swept] [--fresh 8000]

For every solved path of the sweep that has executions, the bound sum_k E[n_k] p_k with p_k
from: the shipped model (conformal quantiles of the checkpoint's held-out pairs, the Gaussian
tail below them); the Gaussian P(d < 0) without calibration; conformal scores of a fresh
collection of `--fresh` pairs (the same collect config, another seed); and the same fresh scores
split by the waypoint's geometric clearance (Mondrian bins). Reported: the fraction of paths
whose executions do not reject "failure <= bound" at 5 % (the bound holds within binomial
noise) and the median bound / observed failure over paths with failures.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from common import markdown_table
from scipy.stats import norm

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import CollectConfig, PlanConfig, load_config
from ccgp_torch.gp.conformal import calibrated_probability
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.planning.risk import exceeds_budget, expected_visits
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import load_world

CLEARANCE_BINS = np.array([-np.inf, 0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, np.inf])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("directory", type=Path)
    parser.add_argument("--setup", default=None, help="default: the experiment's first")
    parser.add_argument("--fresh", type=int, default=8000)
    args = parser.parse_args()
    root = args.directory
    rows = json.loads((root / "results.json").read_text())
    setup = args.setup or rows[0]["setup"]
    collect = load_config(CollectConfig, root / setup / "data" / "config.yaml")
    world, robot = load_world(collect.world), make_robot(collect.robot)
    plan = next(r for r in rows if r["setup"] == setup and r["solved"])
    config = PlanConfig(
        world=collect.world, start=plan["start"], goal=plan["goal"], robot=collect.robot
    )
    predictor = load_predictor(root / setup / "model", config, world, robot)
    x, d = collect_pairs(
        robot,
        world,
        args.fresh,
        collect.seed + 1_000_003,
        collect.label_state,
        collect.line_margin,
        collect.waypoint_spacing,
        collect.robots_per_batch,
        label=collect.label,
    )
    mean, var = predictor.predict_numpy(x.numpy())
    scores = (d.numpy() - mean) / np.sqrt(var)
    fresh = np.sort(scores)
    which = np.digitize(predictor.geometric(x).numpy(), CLEARANCE_BINS)
    bins = {b: np.sort(scores[which == b]) for b in np.unique(which)}
    bounds: dict[str, list[float]] = {k: [] for k in ("shipped", "gaussian", "fresh", "mondrian")}
    observed = []
    for r in rows:
        if r["setup"] != setup or not r["solved"] or "trials" not in r:
            continue
        waypoints = robot.reference_path(np.array(r["states"]), config.waypoint_spacing)
        m, v = predictor.predict_numpy(waypoints)
        t = -m / np.sqrt(v)
        visits = expected_visits(robot, waypoints, 0, 128)
        clearance = predictor.geometric(torch.as_tensor(waypoints)).numpy()
        group = np.digitize(clearance, CLEARANCE_BINS)
        mondrian = [calibrated_probability(bins[b], ti) for b, ti in zip(group, t, strict=True)]
        bounds["shipped"].append(visits @ predictor.collision_probability(m, v))
        bounds["gaussian"].append(visits @ norm.cdf(t))
        bounds["fresh"].append(visits @ calibrated_probability(fresh, t))
        bounds["mondrian"].append(visits @ np.array(mondrian))
        observed.append((r["trials"] - r["successes"], r["trials"]))
    failures = np.array([f / n for f, n in observed])
    some = failures > 0
    table = []
    for name, values in bounds.items():
        b = np.minimum(1.0, np.array(values))
        holds = [not exceeds_budget(f, n, bb) for (f, n), bb in zip(observed, b, strict=True)]
        table.append(
            {
                "probabilities": name,
                "paths": len(b),
                "bound holds": float(np.mean(holds)),
                "median bound / observed": float(np.median(b[some] / failures[some])),
            }
        )
    print(markdown_table(table, list(table[0])))


if __name__ == "__main__":
    main()
