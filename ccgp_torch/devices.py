"""The `device` setting of train and plan configs, resolved to a torch device."""

from __future__ import annotations

import torch

from ccgp_torch.errors import ConfigError


def resolve_device(name: str) -> torch.device:
    """'auto' -> cuda when available, else cpu; 'cuda' without CUDA is a ConfigError."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("field 'device': 'cuda' requested but CUDA is not available; use auto")
    return torch.device(name)
