"""GPyTorch models of d(x), all with a constant mean and ScaleKernel(RBF): an exact GP, SGPR
(collapsed sparse, m inducing points) and SVGP (stochastic variational, minibatches).

The RBF has one lengthscale per input (ARD) by default; `ard=False` gives one for all inputs,
which the forward-kinematics kernel uses on an arm's control points (gp/features.py). The prior
mean is a learned constant by default; `prior_mean="zero"` fixes it at 0 m, so that far from
the data the GP predicts P(d < 0) = 1/2 and the chance constraint refuses such states; with
`prior_mean="geometric"` the model is fitted to d - d_geom with a zero mean (gp/geometric.py),
and an exact GP may then have a noise that follows d_geom (gp/noise.py)."""

from __future__ import annotations

import gpytorch
import torch

from ccgp_torch.gp.noise import GeometricNoise


class ExactGPModel(gpytorch.models.ExactGP):
    """d(x) ~ GP(c, s^2 exp(-||(x - x') / l||^2 / 2)), y = d + N(0, sigma^2).

    Args:
        train_x: (n, D) states; train_y: (n,) signed distances.
        likelihood: a GaussianLikelihood (its sigma^2 unused once `attach_geometric_noise`
            gives each pair its own, sigma^2(d_geom)).
    """

    train_geometry: torch.Tensor

    def __init__(
        self,
        train_x: torch.Tensor,
        train_y: torch.Tensor,
        likelihood: gpytorch.likelihoods.GaussianLikelihood,
        ard: bool = True,
        prior_mean: str = "constant",
    ) -> None:
        super().__init__(train_x, train_y, likelihood)
        self.mean_module = mean_module(prior_mean)
        self.covar_module = scaled_rbf(train_x.shape[-1], ard)
        self.noise_model: GeometricNoise | None = None

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))

    @property
    def rbf(self) -> gpytorch.kernels.ScaleKernel:
        return self.covar_module

    def attach_geometric_noise(
        self, knots: list[float] | tuple[float, ...], floor: float, geometry: torch.Tensor
    ) -> None:
        """Give each pair the noise sigma^2(d_geom) (gp/noise.py); `geometry`: (n,) the
        training states' d_geom (kept, so that the checkpoint rebuilds the same K)."""
        self.noise_model = GeometricNoise(knots, floor).to(geometry)
        self.register_buffer("train_geometry", geometry.detach().clone())

    def train_noise(self) -> torch.Tensor:
        """(n,) the training pairs' noise variances."""
        if self.noise_model is not None:
            return self.noise_model(self.train_geometry)
        return self.likelihood.noise.reshape(-1)[:1].expand(len(self.train_targets))

    def hyperparameters(self) -> dict[str, float | list[float]]:
        values = _hyperparameters(self, self.likelihood)
        if self.noise_model is not None:
            values["noise"] = self.noise_model.smallest
            values["noise_knots"] = self.noise_model.knots.tolist()
            values["noise_variances"] = self.noise_model.at_knots().tolist()
        return values


class ResidualMean(gpytorch.means.ZeroMean):
    """The zero mean of a model whose targets are residuals d - d_geom (prior_mean geometric;
    the frozen predictor adds d_geom back, see gp/geometric.py)."""


def mean_module(prior_mean: str) -> gpytorch.means.Mean:
    """A learned constant ("constant"), 0 ("zero"), or 0 on the residuals ("geometric")."""
    if prior_mean == "geometric":
        return ResidualMean()
    if prior_mean == "zero":
        return gpytorch.means.ZeroMean()
    return gpytorch.means.ConstantMean()


def prior_mean_of(model: GPModel) -> str:
    """ "constant", "zero" or "geometric": the model's kind of prior mean."""
    if isinstance(model.mean_module, ResidualMean):
        return "geometric"
    return "zero" if isinstance(model.mean_module, gpytorch.means.ZeroMean) else "constant"


def prior_constant(model: GPModel) -> float:
    """The prior mean's value (0 for a zero mean)."""
    if prior_mean_of(model) != "constant":
        return 0.0
    return float(model.mean_module.constant.detach())


def scaled_rbf(dim: int, ard: bool) -> gpytorch.kernels.ScaleKernel:
    """ScaleKernel(RBF) on `dim` inputs, one lengthscale per input when `ard`."""
    return gpytorch.kernels.ScaleKernel(
        gpytorch.kernels.RBFKernel(ard_num_dims=dim if ard else None)
    )


def build_exact_gp(
    train_x: torch.Tensor, train_y: torch.Tensor, ard: bool = True, prior_mean: str = "constant"
) -> tuple[ExactGPModel, gpytorch.likelihoods.GaussianLikelihood]:
    """An untrained exact GP on (train_x, train_y), in their dtype and on their device."""
    likelihood = gpytorch.likelihoods.GaussianLikelihood()
    model = ExactGPModel(train_x, train_y, likelihood, ard, prior_mean)
    return model.to(train_x), likelihood.to(train_x)


class SGPRModel(gpytorch.models.ExactGP):
    """Titsias' sparse GP regression (SGPR): the RBF kernel through m learned inducing points.

    GPyTorch's InducingPointKernel trains on the collapsed variational bound; at prediction it
    uses the Nystrom kernel with a FITC-like diagonal correction (or, without it, the SoR
    predictive, whose variance vanishes away from the inducing points). The frozen predictor
    uses the posterior that the bound optimises, Titsias' q(f) (the DTC predictive), which keeps
    the prior variance away from the inducing points (see GPPredictor.sgpr).
    """

    def __init__(
        self,
        train_x: torch.Tensor,
        train_y: torch.Tensor,
        likelihood: gpytorch.likelihoods.GaussianLikelihood,
        inducing_points: torch.Tensor,
        ard: bool = True,
        prior_mean: str = "constant",
    ) -> None:
        super().__init__(train_x, train_y, likelihood)
        self.mean_module = mean_module(prior_mean)
        self.covar_module = gpytorch.kernels.InducingPointKernel(
            scaled_rbf(train_x.shape[-1], ard), inducing_points.clone(), likelihood
        )

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))

    @property
    def rbf(self) -> gpytorch.kernels.ScaleKernel:
        return self.covar_module.base_kernel

    @property
    def inducing_points(self) -> torch.Tensor:
        return self.covar_module.inducing_points

    def hyperparameters(self) -> dict[str, float | list[float]]:
        return _hyperparameters(self, self.likelihood)


class SVGPModel(gpytorch.models.ApproximateGP):
    """Stochastic variational GP (Hensman et al.): m inducing points, whitened q(u) = N(m, S),
    trained on minibatches, so its cost per step does not grow with the dataset."""

    def __init__(
        self, inducing_points: torch.Tensor, ard: bool = True, prior_mean: str = "constant"
    ) -> None:
        m, dim = inducing_points.shape
        distribution = gpytorch.variational.CholeskyVariationalDistribution(m)
        strategy = gpytorch.variational.VariationalStrategy(
            self, inducing_points.clone(), distribution, learn_inducing_locations=True
        )
        super().__init__(strategy)
        self.mean_module = mean_module(prior_mean)
        self.covar_module = scaled_rbf(dim, ard)
        self.likelihood = gpytorch.likelihoods.GaussianLikelihood()

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))

    @property
    def rbf(self) -> gpytorch.kernels.ScaleKernel:
        return self.covar_module

    @property
    def inducing_points(self) -> torch.Tensor:
        return self.variational_strategy.inducing_points

    def hyperparameters(self) -> dict[str, float | list[float]]:
        return _hyperparameters(self, self.likelihood)


GPModel = ExactGPModel | SGPRModel | SVGPModel


def _hyperparameters(model: GPModel, likelihood: gpytorch.likelihoods.GaussianLikelihood) -> dict:
    """The fitted hyperparameters in natural units, for metadata and reports."""
    return {
        "mean": prior_constant(model),
        "lengthscale": model.rbf.base_kernel.lengthscale.detach().reshape(-1).tolist(),
        "outputscale": float(model.rbf.outputscale.detach()),
        "noise": float(likelihood.noise.detach().reshape(-1)[0]),
    }


def build_sgpr(
    train_x: torch.Tensor,
    train_y: torch.Tensor,
    inducing_points: torch.Tensor,
    ard: bool = True,
    prior_mean: str = "constant",
) -> SGPRModel:
    """An untrained SGPR on (train_x, train_y) with the given initial inducing points."""
    likelihood = gpytorch.likelihoods.GaussianLikelihood().to(train_x)
    return SGPRModel(train_x, train_y, likelihood, inducing_points, ard, prior_mean).to(train_x)


def build_svgp(
    inducing_points: torch.Tensor, ard: bool = True, prior_mean: str = "constant"
) -> SVGPModel:
    """An untrained SVGP with the given initial inducing points, in their dtype and device."""
    return SVGPModel(inducing_points, ard, prior_mean).to(inducing_points)
