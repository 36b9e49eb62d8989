"""GPyTorch models of d(x): an exact GP with a constant mean and ScaleKernel(RBF-ARD)."""

from __future__ import annotations

import gpytorch
import torch


class ExactGPModel(gpytorch.models.ExactGP):
    """d(x) ~ GP(c, s^2 exp(-||(x - x') / l||^2 / 2)), y = d + N(0, sigma^2).

    Args:
        train_x: (n, D) states; train_y: (n,) signed distances.
        likelihood: a GaussianLikelihood.
    """

    def __init__(
        self,
        train_x: torch.Tensor,
        train_y: torch.Tensor,
        likelihood: gpytorch.likelihoods.GaussianLikelihood,
    ) -> None:
        super().__init__(train_x, train_y, likelihood)
        self.mean_module = gpytorch.means.ConstantMean()
        self.covar_module = gpytorch.kernels.ScaleKernel(
            gpytorch.kernels.RBFKernel(ard_num_dims=train_x.shape[-1])
        )

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))

    def hyperparameters(self) -> dict[str, float | list[float]]:
        """The fitted hyperparameters in natural units, for metadata and reports."""
        return {
            "mean": float(self.mean_module.constant.detach()),
            "lengthscale": self.covar_module.base_kernel.lengthscale.detach().reshape(-1).tolist(),
            "outputscale": float(self.covar_module.outputscale.detach()),
            "noise": float(self.likelihood.noise.detach().reshape(-1)[0]),
        }


def build_exact_gp(
    train_x: torch.Tensor, train_y: torch.Tensor
) -> tuple[ExactGPModel, gpytorch.likelihoods.GaussianLikelihood]:
    """An untrained exact GP on (train_x, train_y), in their dtype and on their device."""
    likelihood = gpytorch.likelihoods.GaussianLikelihood()
    model = ExactGPModel(train_x, train_y, likelihood)
    return model.to(train_x), likelihood.to(train_x)
