"""The executions' path-failure bound against closed forms and the binomial distribution."""

from __future__ import annotations

import pytest
from scipy.stats import binom

from ccgp_torch.risk import clopper_pearson_upper


@pytest.mark.parametrize("trials", [10, 100, 1000])
def test_no_failure_has_the_closed_form_bound(trials):
    # P(Bin(n, p) = 0) = (1 - p)^n = 0.05  =>  p = 1 - 0.05^(1/n)  (the "rule of three" ~3/n).
    assert clopper_pearson_upper(0, trials) == pytest.approx(1 - 0.05 ** (1 / trials))


@pytest.mark.parametrize("failures,trials", [(1, 10), (9, 100), (50, 1000), (99, 100)])
def test_the_bound_is_where_the_binomial_tail_is_five_percent(failures, trials):
    upper = clopper_pearson_upper(failures, trials)
    assert failures / trials < upper < 1
    assert binom.cdf(failures, trials, upper) == pytest.approx(0.05, abs=1e-9)


def test_edge_cases_and_bad_counts():
    assert clopper_pearson_upper(5, 5) == 1.0
    assert clopper_pearson_upper(3, 100, 0.99) > clopper_pearson_upper(3, 100, 0.95)
    with pytest.raises(ValueError, match="failures <= trials"):
        clopper_pearson_upper(6, 5)
