"""The validators by their config's `kind`, like gp/kinds.py for GP kinds: `build_validator`
is the only place that looks a validator up; a new one is one more class in VALIDATORS (and
its config in ValidatorConfig, which a test keeps equal to this registry)."""

from __future__ import annotations

from ccgp_torch.config import ValidatorConfig
from ccgp_torch.gp.predictor import GPPredictor
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.planning.validators import (
    DenseValidator,
    GeometricValidator,
    ShgoValidator,
    Validator,
)
from ccgp_torch.robots import Robot
from ccgp_torch.worlds import Scene, World

VALIDATORS: dict[str, type[Validator]] = {
    cls.name: cls for cls in (DenseValidator, ShgoValidator, CertifiedValidator, GeometricValidator)
}


def build_validator(
    config: ValidatorConfig,
    predictor: GPPredictor,
    delta: float,
    world: World | Scene,
    robot: Robot,
) -> Validator:
    """The validator a plan config names, with its settings (geometric ignores delta)."""
    return VALIDATORS[config.kind].from_config(config, predictor, delta, world, robot)
