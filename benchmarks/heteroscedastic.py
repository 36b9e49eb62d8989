"""Does an input-dependent noise model pay? The geometric-mean GP against a most-likely
heteroscedastic GP (Kersting et al. 2007) on the same residuals, scored on a fresh collection.

    python benchmarks/heteroscedastic.py [--worlds demo doorway density30] [--rows 2000]

Per world (linear robot, labels at the true state): `rows` training pairs (seed 0) and a fresh
test collection (seed 1). Homoscedastic: the exact GP of r = d - d_geom (prior_mean geometric).
Heteroscedastic: (1) that GP; (2) z_i = log((r_i - E[r(x_i)])^2 + 1e-8) at the training states;
(3) an exact GP of z; (4) the residual GP refitted with GPyTorch's FixedNoiseGaussianLikelihood at
noise exp(E[z] + 1.27) per pair (E[log chi2_1] = -1.27); predictions add the noise GP's
exp(E[z(x*)] + 1.27). Reported on the test pairs, all and near obstacles (d_geom < 0.5 m): NLL and
the fraction below E[d] - q sqrt(V) at the Gaussian q of delta = 5 % (nominal 5 %).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import gpytorch
import torch
from common import markdown_table

from ccgp_torch.chance import threshold
from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import LinearRobotConfig
from ccgp_torch.gp import fit_exact_gp, freeze
from ccgp_torch.gp.fit import MAX_CHOLESKY
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import load_world

WORLDS = Path(__file__).resolve().parents[1] / "configs" / "worlds"
CHI2_LOG_MEAN = 1.2704  # -E[log chi2_1]


def scores(mean, var, d, near) -> dict[str, float]:
    err = mean - d
    nll = 0.5 * (err.square() / var + torch.log(2 * math.pi * var))
    below = d < mean - math.sqrt(2) * threshold(0.05) * var.sqrt()
    return {
        "nll": float(nll.mean()),
        "nll near": float(nll[near].mean()),
        "miss 5 %": float(below.double().mean()),
        "miss 5 % near": float(below[near].double().mean()),
    }


def fixed_noise_gp(x, r, noise, model):
    """The residual GP with per-pair noise, started from `model`'s kernel, refitted."""
    likelihood = gpytorch.likelihoods.FixedNoiseGaussianLikelihood(noise=noise)
    gp = type(model)(x, r, gpytorch.likelihoods.GaussianLikelihood(), True, "geometric")
    gp.likelihood = likelihood
    gp.covar_module.load_state_dict(model.covar_module.state_dict())
    gp = gp.to(x)
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(likelihood, gp)
    optimizer = torch.optim.Adam(gp.covar_module.parameters(), lr=0.05)
    gp.train()
    with gpytorch.settings.max_cholesky_size(MAX_CHOLESKY):
        for _ in range(60):
            optimizer.zero_grad()
            loss = -mll(gp(x), r)
            loss.backward()
            optimizer.step()
    gp.eval()
    return gp


def evaluate(name: str, rows: int) -> list[dict]:
    world = load_world(WORLDS / f"{name}.yaml")
    robot = make_robot(LinearRobotConfig())
    geometric = GeometricMean(robot, world)
    x, d = collect_pairs(robot, world, rows, 0, "true", 2.0, 0.5, 100)
    tx, td = collect_pairs(robot, world, rows, 1, "true", 2.0, 0.5, 100)
    near = geometric(tx) < 0.5
    r = d - geometric(x)
    model, _ = fit_exact_gp(
        x, r, iterations=100, learning_rate=0.1, progress=False, prior_mean="geometric"
    )
    homo = freeze(model, geometric=geometric)
    out = [{"world": name, "model": "homoscedastic", **scores(*homo.predict(tx), td, near)}]
    fitted, _ = homo.predict(x)
    z = torch.log((d - fitted).square() + 1e-8)
    noise_model, _ = fit_exact_gp(x, z, iterations=100, learning_rate=0.1, progress=False)
    noise_gp = freeze(noise_model, include_noise=False)

    def noise_at(q):
        return torch.exp(noise_gp.predict(q)[0] + CHI2_LOG_MEAN).clamp_min(1e-6)

    hetero = fixed_noise_gp(x, r, noise_at(x), model)
    with torch.no_grad(), gpytorch.settings.max_cholesky_size(MAX_CHOLESKY):
        latent = hetero(tx)
    mean = geometric(tx) + latent.mean
    var = latent.variance + noise_at(tx)
    out.append({"world": name, "model": "heteroscedastic", **scores(mean, var, td, near)})
    for row in out:
        row["near pairs"] = int(near.sum())
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--worlds", nargs="+", default=["demo", "doorway", "density30"])
    parser.add_argument("--rows", type=int, default=2000)
    args = parser.parse_args()
    torch.manual_seed(0)
    rows = [row for name in args.worlds for row in evaluate(name, args.rows)]
    print(markdown_table(rows, list(rows[0])))


if __name__ == "__main__":
    main()
