"""GP models of distance-to-collision: models, fitting, checkpoints, the frozen predictor."""

from ccgp_torch.gp.checkpoint import load_checkpoint, save_checkpoint
from ccgp_torch.gp.fit import fit_exact_gp, fit_sgpr, fit_svgp
from ccgp_torch.gp.models import ExactGPModel, GPModel, SGPRModel, SVGPModel
from ccgp_torch.gp.predictor import GPPredictor

__all__ = [
    "ExactGPModel",
    "GPModel",
    "GPPredictor",
    "SGPRModel",
    "SVGPModel",
    "fit_exact_gp",
    "fit_sgpr",
    "fit_svgp",
    "load_checkpoint",
    "save_checkpoint",
]
