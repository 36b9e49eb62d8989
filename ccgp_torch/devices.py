"""The `device` setting of train and plan configs, resolved to a torch device; the dtype and
device of a tensor as torch's factories take them."""

from __future__ import annotations

from typing import TypedDict

import torch

from ccgp_torch.errors import ConfigError


def resolve_device(name: str) -> torch.device:
    """'auto' -> cuda when available, else cpu; 'cuda' without CUDA is a ConfigError."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("field 'device': 'cuda' requested but CUDA is not available; use auto")
    return torch.device(name)


class TensorOptions(TypedDict):
    """A tensor's dtype and device, passed on as `torch.zeros(..., **options)`."""

    dtype: torch.dtype
    device: torch.device


def options_of(tensor: torch.Tensor) -> TensorOptions:
    """The dtype and device of `tensor`, for new tensors beside it."""
    return {"dtype": tensor.dtype, "device": tensor.device}
