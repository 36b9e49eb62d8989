"""A path's collision risk as executions show it: the observed failure and its one-sided
Clopper-Pearson upper bound (the start of path-level risk; see DESIGN.md, section 5)."""

from __future__ import annotations

from scipy.stats import beta


def clopper_pearson_upper(failures: int, trials: int, confidence: float = 0.95) -> float:
    """The one-sided upper confidence bound of a failure probability from `failures` of
    `trials` independent executions: the p with P(Binomial(trials, p) <= failures) =
    1 - confidence (exact, conservative; 1 when every trial failed)."""
    if not 0 <= failures <= trials or trials < 1:
        raise ValueError(f"need 0 <= failures <= trials and trials >= 1, got {failures}/{trials}")
    if failures == trials:
        return 1.0
    return float(beta.ppf(confidence, failures + 1, trials - failures))
