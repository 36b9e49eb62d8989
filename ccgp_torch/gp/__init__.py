"""GP models of distance-to-collision: models, their kinds, fitting, checkpoints, and the frozen
predictor."""

from ccgp_torch.gp.checkpoint import CheckpointMeta, load_checkpoint, save_checkpoint
from ccgp_torch.gp.fit import fit_exact_gp, fit_sgpr, fit_svgp
from ccgp_torch.gp.kinds import KINDS, FitOptions, freeze, kind_of
from ccgp_torch.gp.models import ExactGPModel, GPModel, SGPRModel, SVGPModel
from ccgp_torch.gp.predictor import GPPredictor

__all__ = [
    "KINDS",
    "CheckpointMeta",
    "ExactGPModel",
    "FitOptions",
    "GPModel",
    "GPPredictor",
    "SGPRModel",
    "SVGPModel",
    "fit_exact_gp",
    "fit_sgpr",
    "fit_svgp",
    "freeze",
    "kind_of",
    "load_checkpoint",
    "save_checkpoint",
]
