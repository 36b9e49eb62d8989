"""The report's path-risk tables against hand-computed values: the binomial test per path, the
bound's coverage and ratio, and lengths compared at equal observed failure."""

from __future__ import annotations

import pytest

from ccgp_torch.report import matched_lengths, paired_lengths, risk_summary


def _row(planner, failures, bound, length, delta=None, risk=None, trials=1000, pair=0):
    return {
        "setup": "main",
        "pair": pair,
        "planner": planner,
        "delta": delta,
        "risk": risk,
        "solved": True,
        "trials": trials,
        "successes": trials - failures,
        "success_rate": 1 - failures / trials,
        "risk_bound": bound,
        "length": length,
        **({"allocated_delta": 0.01} if risk is not None else {}),
    }


def test_budget_test_and_bound_coverage_per_path():
    rows = [
        _row("B", 40, 0.05, 10.0, risk=0.05),  # 4 % <= 5 %: passes; bound holds
        _row("B", 70, 0.05, 9.0, risk=0.05),  # 7 % of 1000 rejects 5 % and the bound 5 %
        _row("B", 0, 0.05, 11.0, risk=0.05),  # no failure: ratio undefined, left out
    ]
    (line,) = risk_summary(rows)
    assert line["risk"] == 0.05 and line["paths"] == 3
    assert line["fail_test"] == pytest.approx(1 / 3)
    assert line["bound_holds"] == pytest.approx(2 / 3)
    assert line["median_bound_ratio"] == pytest.approx(((0.05 / 0.04) + (0.05 / 0.07)) / 2)
    assert line["mean_failure"] == pytest.approx(0.11 / 3) and line["median_length"] == 10.0


def test_lengths_are_compared_at_equal_observed_failure_on_common_pairs():
    rows = []
    for pair in (0, 1):  # both pairs alike
        rows += [
            # per-state: failure 2 % at delta 0.01 (length 10), 6 % at 0.05 (length 8)
            _row("P", 20, 0.1, 10.0, delta=0.01, pair=pair),
            _row("P", 60, 0.2, 8.0, delta=0.05, pair=pair),
            # budgeted at 4 %: against the per-state paths at delta 0.03 (length 9)
            _row("B", 30, 0.04, 9.5, risk=0.04, pair=pair),
            _row("B", 5, 0.01, 12.0, risk=0.01, pair=pair),
            # a delta-free planner failing 2.5 %: the budgeted length at risk 0.025
            _row("L", 25, 0.3, 11.0, pair=pair),
        ]
    # A pair that only the budgeted planner solved, very long: not compared.
    rows += [
        _row("B", 0, 0.04, 50.0, risk=0.04, pair=2),
        _row("B", 0, 0.01, 50.0, risk=0.01, pair=2),
    ]
    rows += [{**_row("P", 0, 0.1, 1.0, delta=d, pair=2), "solved": False} for d in (0.01, 0.05)]
    matched = matched_lengths(rows)
    at_4 = next(m for m in matched if m["other"] == "P" and m["risk"] == 0.04)
    assert at_4["pairs"] == 2 and at_4["other_delta"] == pytest.approx(0.03)
    assert at_4["other_length"] == pytest.approx(9.0) and at_4["ratio"] == pytest.approx(9.5 / 9)
    assert not [m for m in matched if m["other"] == "P" and m["risk"] == 0.01]  # below 2 %
    lqg = next(m for m in matched if m["other"] == "L")
    assert lqg["risk"] == pytest.approx(0.025) and lqg["pairs"] == 2
    assert lqg["budgeted_length"] == pytest.approx(12.0 + (0.025 - 0.01) / 0.03 * (9.5 - 12.0))
    assert lqg["ratio"] == pytest.approx(lqg["budgeted_length"] / 11.0)


def test_budgeted_and_delta_free_paths_are_compared_on_the_pairs_both_solved():
    rows = [
        _row("B", 10, 0.05, 9.0, risk=0.05, pair=0),
        _row("B", 30, 0.05, 8.0, risk=0.05, pair=1),
        _row("B", 0, 0.05, 30.0, risk=0.05, pair=2),  # LQG-MP did not solve pair 2
        _row("L", 20, 0.2, 10.0, pair=0),
        _row("L", 50, 0.2, 10.0, pair=1),
        {**_row("L", 0, 0.2, 5.0, pair=2), "solved": False},
    ]
    (m,) = paired_lengths(rows)
    assert (m["budgeted"], m["risk"], m["other"], m["pairs"]) == ("B", 0.05, "L", 2)
    assert m["budgeted_length"] == pytest.approx(8.5) and m["other_length"] == 10.0
    assert m["length_ratio"] == pytest.approx((0.9 + 0.8) / 2)
    assert m["budgeted_failure"] == pytest.approx(0.02)
    assert m["other_failure"] == pytest.approx(0.035)
