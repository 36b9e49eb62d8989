"""ccgp_torch: chance-constrained motion planning with GP models of distance-to-collision.

What a script needs, from the package root (README "Python"): configs, datasets and
checkpoints, worlds and robots, the validator, planning and execution, and the stages the CLI
runs. The names load their modules on first use, so `import ccgp_torch` stays light and
`ccgp collect` never loads OMPL.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ccgp_torch.caches import use_keyed_numba_cache

__version__ = "0.1.0"
use_keyed_numba_cache()  # before any compiled function is defined (ccgp_torch/caches.py)

# name -> the module that defines it
_EXPORTS = {
    "CollectConfig": "ccgp_torch.config",
    "ExperimentConfig": "ccgp_torch.config",
    "PlanConfig": "ccgp_torch.config",
    "TrainConfig": "ccgp_torch.config",
    "load_config": "ccgp_torch.config",
    "read_dataset": "ccgp_torch.data",
    "GPPredictor": "ccgp_torch.gp",
    "freeze": "ccgp_torch.gp",
    "load_checkpoint": "ccgp_torch.gp",
    "make_robot": "ccgp_torch.robots",
    "load_world_for": "ccgp_torch.stages",
    "run_collect": "ccgp_torch.stages",
    "run_train": "ccgp_torch.stages",
    "run_plan": "ccgp_torch.stages",
    "load_predictor": "ccgp_torch.gp.loading",
    "build_validator": "ccgp_torch.planning.registry",
    "plan_and_execute": "ccgp_torch.planning.workflow",
    "PlanOutcome": "ccgp_torch.planning.workflow",
    "plan_path": "ccgp_torch.planning.ompl",
    "execute_path": "ccgp_torch.planning.execution",
}
__all__ = [
    "CollectConfig",
    "ExperimentConfig",
    "GPPredictor",
    "PlanConfig",
    "PlanOutcome",
    "TrainConfig",
    "build_validator",
    "execute_path",
    "freeze",
    "load_checkpoint",
    "load_config",
    "load_predictor",
    "load_world_for",
    "make_robot",
    "plan_and_execute",
    "plan_path",
    "read_dataset",
    "run_collect",
    "run_plan",
    "run_train",
]

if TYPE_CHECKING:
    from ccgp_torch.config import (
        CollectConfig,
        ExperimentConfig,
        PlanConfig,
        TrainConfig,
        load_config,
    )
    from ccgp_torch.data import read_dataset
    from ccgp_torch.gp import GPPredictor, freeze, load_checkpoint
    from ccgp_torch.gp.loading import load_predictor
    from ccgp_torch.planning.execution import execute_path
    from ccgp_torch.planning.ompl import plan_path
    from ccgp_torch.planning.registry import build_validator
    from ccgp_torch.planning.workflow import PlanOutcome, plan_and_execute
    from ccgp_torch.robots import make_robot
    from ccgp_torch.stages import load_world_for, run_collect, run_plan, run_train


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'ccgp_torch' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)


def __dir__() -> list[str]:
    return [*globals(), *__all__]
