"""The chance constraint: g >= c(delta) exactly when the Gaussian P(d < 0) <= delta."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.stats import norm

from ccgp_torch.chance import collision_probability, g_value, threshold


@pytest.mark.parametrize("delta", [0.01, 0.05, 0.1, 0.2, 0.45])
def test_threshold_is_equivalent_to_gaussian_tail(delta):
    rng = np.random.default_rng(0)
    mean = rng.uniform(-1, 3, 5000)
    var = rng.uniform(0.01, 2, 5000)
    g = g_value(torch.as_tensor(mean), torch.as_tensor(var)).numpy()
    p = norm.cdf(-mean / np.sqrt(var))  # scipy's tail, an independent truth
    keep = np.abs(p - delta) > 1e-9  # ignore ties at round-off
    np.testing.assert_array_equal((g >= threshold(delta))[keep], (p <= delta)[keep])
    np.testing.assert_allclose(
        collision_probability(torch.as_tensor(mean), torch.as_tensor(var)).numpy(), p, atol=1e-12
    )


def test_threshold_rejects_delta_outside_open_interval():
    for delta in (0.0, 0.5, -0.1, 0.7):
        with pytest.raises(ValueError):
            threshold(delta)
