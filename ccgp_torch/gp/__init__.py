"""GP models of distance-to-collision: models, fitting, checkpoints, the frozen predictor."""

from ccgp_torch.gp.checkpoint import load_checkpoint, save_checkpoint
from ccgp_torch.gp.fit import fit_exact_gp
from ccgp_torch.gp.models import ExactGPModel
from ccgp_torch.gp.predictor import ExactPredictor

__all__ = ["ExactGPModel", "ExactPredictor", "fit_exact_gp", "load_checkpoint", "save_checkpoint"]
