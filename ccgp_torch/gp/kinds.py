"""The GP kinds (exact, sgpr, svgp): each is one class here that knows how to fit its model,
freeze it into the plan-time predictor, and lay it out in a checkpoint.

Nothing else in the toolkit asks which kind a model is: stages fit with `KINDS[name].fit`,
checkpoints save and rebuild through `kind_of(model)` and `KINDS[meta.model]`, and `freeze`
turns any fitted model into a GPPredictor. A new kind is one more class in KINDS (and its name
in TrainConfig.model, which a test keeps equal to KINDS).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from ccgp_torch.errors import ConfigError
from ccgp_torch.gp.features import FeatureMap, feature_map
from ccgp_torch.gp.fit import fit_exact_gp, fit_sgpr, fit_svgp
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.gp.models import (
    ExactGPModel,
    GPModel,
    SGPRModel,
    SVGPModel,
    build_exact_gp,
    build_sgpr,
    build_svgp,
    prior_constant,
)
from ccgp_torch.gp.predictor import GPPredictor


@dataclass(frozen=True)
class FitOptions:
    """How to fit a model: TrainConfig's fields as plain values (its defaults are the only ones).

    Attributes:
        iterations, learning_rate, optimizer: of the optimiser loop (gp/fit.py).
        ard: one lengthscale per input (False: one for all, the fk kernel's).
        prior_mean: "constant" or "zero".
        inducing_points, batch_size: sparse models only.
        seed: seeds the inducing points' start, minibatches and q(u)'s start.
        noise_floor: the noise variance's lower bound, in the labels' units squared.
        noise_knots: the d_geom knots of a geometric noise (exact GP only; gp/noise.py), or
            None for one noise variance.
    """

    iterations: int
    learning_rate: float
    optimizer: str
    ard: bool
    prior_mean: str
    inducing_points: int
    batch_size: int
    seed: int
    noise_floor: float
    noise_knots: tuple[float, ...] | None = None
    progress: bool = True

    def common(self) -> dict[str, int | float | bool | str]:
        """The arguments every fit function of gp/fit.py takes."""
        return {
            "iterations": self.iterations,
            "learning_rate": self.learning_rate,
            "progress": self.progress,
            "ard": self.ard,
            "prior_mean": self.prior_mean,
            "noise_floor": self.noise_floor,
        }


def _posterior_hyperparameters(model: GPModel) -> tuple[torch.Tensor, float, float, float]:
    """(lengthscale, outputscale, noise, prior mean) of a fitted model, as GPPredictor takes."""
    rbf = model.rbf
    return (
        rbf.base_kernel.lengthscale.detach(),
        float(rbf.outputscale.detach()),
        float(model.likelihood.noise.detach().reshape(-1)[0]),
        prior_constant(model),
    )


class GPKind:
    """One kind of GP model. Attributes:

    name: its name in configs and checkpoints; model_class: its GPyTorch class.
    inducing_key: the state_dict key of its inducing points (None: it has none).
    keeps_data: whether its checkpoint carries the training data (an exact GP and SGPR predict
        from it; GPyTorch issues #677, #1787).
    """

    name: ClassVar[str]
    model_class: ClassVar[type]
    inducing_key: ClassVar[str | None] = None
    keeps_data: ClassVar[bool] = True

    def fit(
        self,
        x: torch.Tensor,
        y: torch.Tensor,
        options: FitOptions,
        geometry: torch.Tensor | None = None,
    ):
        """Fit a model to (x (n, D), y (n,)) (`geometry`: (n,) d_geom, for a geometric noise);
        returns (model in eval mode, losses)."""
        raise NotImplementedError

    def freeze(self, model: GPModel, include_noise: bool) -> GPPredictor:
        """The model's posterior with every solve cached."""
        raise NotImplementedError

    def rebuild(
        self,
        train_x: torch.Tensor | None,
        train_y: torch.Tensor | None,
        inducing: torch.Tensor | None,
        ard: bool,
        prior_mean: str,
        noise_knots: list[float] | None = None,
    ) -> GPModel:
        """An untrained model of this kind, shaped to receive a checkpoint's weights."""
        raise NotImplementedError


class ExactKind(GPKind):
    name, model_class = "exact", ExactGPModel

    def fit(self, x, y, options, geometry=None):
        knots = options.noise_knots
        return fit_exact_gp(
            x, y, optimizer=options.optimizer, geometry=geometry, noise_knots=knots,
            **options.common(),
        )  # fmt: skip

    def freeze(self, model, include_noise):
        train = (model.train_inputs[0].detach(), model.train_targets.detach())
        lengthscale, outputscale, noise, mean = _posterior_hyperparameters(model)
        if model.noise_model is None:
            return GPPredictor.exact(*train, lengthscale, outputscale, noise, mean, include_noise)
        with torch.no_grad():
            noises = model.train_noise()
        predictor = GPPredictor.exact(*train, lengthscale, outputscale, noises, mean, include_noise)
        predictor.noise_model = model.noise_model
        predictor.noise = model.noise_model.smallest
        return predictor

    def rebuild(self, train_x, train_y, inducing, ard, prior_mean, noise_knots=None):
        model = build_exact_gp(train_x, train_y, ard, prior_mean)[0]
        if noise_knots is not None:  # shaped only: the checkpoint holds its values
            model.attach_geometric_noise(noise_knots, 0.0, torch.zeros_like(train_y))
        return model


class SGPRKind(GPKind):
    name, model_class = "sgpr", SGPRModel
    inducing_key = "covar_module.inducing_points"

    def fit(self, x, y, options, geometry=None):
        return fit_sgpr(
            x,
            y,
            options.inducing_points,
            seed=options.seed,
            optimizer=options.optimizer,
            **options.common(),
        )

    def freeze(self, model, include_noise):
        train = (model.train_inputs[0].detach(), model.train_targets.detach())
        inducing = model.inducing_points.detach()
        return GPPredictor.sgpr(*train, inducing, *_posterior_hyperparameters(model), include_noise)

    def rebuild(self, train_x, train_y, inducing, ard, prior_mean, noise_knots=None):
        return build_sgpr(train_x, train_y, inducing, ard, prior_mean)


class SVGPKind(GPKind):
    name, model_class = "svgp", SVGPModel
    inducing_key = "variational_strategy.inducing_points"
    keeps_data = False  # its inducing points and q(u) are the whole posterior

    def fit(self, x, y, options, geometry=None):
        return fit_svgp(
            x,
            y,
            options.inducing_points,
            batch_size=options.batch_size,
            seed=options.seed,
            **options.common(),
        )

    def freeze(self, model, include_noise):
        q = model.variational_strategy._variational_distribution
        return GPPredictor.svgp(
            model.inducing_points.detach(),
            q.variational_mean.detach(),
            torch.tril(q.chol_variational_covar.detach()),
            *_posterior_hyperparameters(model),
            include_noise,
            jitter=model.variational_strategy.jitter_val,
        )

    def rebuild(self, train_x, train_y, inducing, ard, prior_mean, noise_knots=None):
        return build_svgp(inducing, ard, prior_mean)


KINDS: dict[str, GPKind] = {kind.name: kind for kind in (ExactKind(), SGPRKind(), SVGPKind())}


def kind_of(model: GPModel) -> GPKind:
    """The kind of a fitted model."""
    for kind in KINDS.values():
        if type(model) is kind.model_class:
            return kind
    raise TypeError(f"{type(model).__name__} is not a GP model of ccgp_torch ({', '.join(KINDS)})")


def freeze(
    model: GPModel,
    include_noise: bool = True,
    features: str | FeatureMap = "identity",
    geometric: GeometricMean | None = None,
    inducing: int | None = None,
) -> GPPredictor:
    """The frozen predictor of a fitted model (trained on `features`' features of the states).

    Args:
        include_noise: whether its variance is predictive (latent + noise) or latent only.
        features: the feature map's name, or the map (an arm's fk map needs its kinematics).
        geometric: the geometric prior mean of a model fitted to d - d_geom (else None).
        inducing: freeze an exact GP as an SGPR on this many of its training inputs, for
            planning: the same hyperparameters and data, the inducing points picked by the
            greedy pivoted Cholesky of the training kernel matrix (each pivot the input the
            chosen ones explain least; Harbrecht et al., linear_operator's pivoted_cholesky).
            A prediction then costs O(m^2) instead of O(n^2); gp.loading checks the loss.

    Raises:
        ConfigError: `inducing` for a model that is not an exact GP.
    """
    if getattr(model, "noise_model", None) is not None and inducing is not None:
        raise ConfigError(
            "field 'inducing': a model with a geometric noise plans exact (inducing: null)",
            "inducing",
        )
    if inducing is None:
        predictor = kind_of(model).freeze(model, include_noise)
    elif kind_of(model).name != "exact":
        raise ConfigError(
            f"field 'inducing': a sparse planning model is frozen from an exact GP; this "
            f"checkpoint's is {kind_of(model).name} (plan with inducing: null)"
        )
    else:
        from linear_operator.functions import pivoted_cholesky

        x, y = model.train_inputs[0].detach(), model.train_targets.detach()
        with torch.no_grad():
            _, pivots = pivoted_cholesky(model.covar_module(x), rank=inducing, return_pivots=True)
        hyper = _posterior_hyperparameters(model)
        predictor = GPPredictor.sgpr(x, y, x[pivots[:inducing]], *hyper, include_noise)
    predictor.feature_map = features if isinstance(features, FeatureMap) else feature_map(features)
    predictor.geometric = geometric
    return predictor
