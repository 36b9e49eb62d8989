"""Colouring g-values: red below the threshold c, green above, white at c."""

from __future__ import annotations

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import TwoSlopeNorm

G_CMAP = "RdYlGn"


def g_norm(values: np.ndarray, c: float) -> TwoSlopeNorm:
    """A norm centred at c, spanning the finite range of `values`."""
    finite = values[np.isfinite(values)]
    lo = min(float(finite.min()) if finite.size else c - 1, c - 1e-6)
    hi = max(float(finite.max()) if finite.size else c + 1, c + 1e-6)
    return TwoSlopeNorm(vcenter=c, vmin=lo, vmax=hi)


def g_colors(values: np.ndarray, c: float, norm: TwoSlopeNorm | None = None) -> np.ndarray:
    """(...,) g -> (..., 3) uint8 RGB."""
    norm = norm or g_norm(values, c)
    rgba = colormaps[G_CMAP](norm(values))
    return (rgba[..., :3] * 255).astype(np.uint8)
