"""The path-risk part of an experiment's report: the observed failure against the model's
bound and the budget per (setup, planner, level), and budgeted paths' lengths against the
per-state planners' at equal observed failure."""

from __future__ import annotations

from collections import defaultdict
from typing import TypedDict

import numpy as np

from ccgp_torch.planning.records import LevelKind, SweepRow
from ccgp_torch.planning.risk import ObservedRisk
from ccgp_torch.report_tables import (
    Line,
    cell,
    groups,
    level_fields,
    level_text,
    median,
    sort_key,
)

ByPair = dict[int, SweepRow]  # a group's solved paths by pair


class RiskLine(Line, total=False):
    """A line of the path-risk table: the observed failure, the bound's coverage and (for a
    budgeted planner) the binomial test of failure <= Δ and the allocated δ."""

    paths: int
    mean_failure: float
    median_failure: float
    bound_holds: float
    median_bound_ratio: float
    median_length: float
    fail_test: float
    median_allocated_delta: float


class MatchedLine(TypedDict):
    """A budgeted planner against another at equal observed failure."""

    setup: str
    budgeted: str
    risk: float
    other: str
    other_delta: float | None
    pairs: int
    budgeted_length: float
    other_length: float
    ratio: float


class PairedLine(TypedDict):
    """A budgeted planner against a δ-free one on the pairs both solved."""

    setup: str
    budgeted: str
    risk: float
    other: str
    pairs: int
    budgeted_length: float
    other_length: float
    length_ratio: float
    budgeted_failure: float
    other_failure: float
    budgeted_median_failure: float
    other_median_failure: float


def _observed(row: SweepRow) -> ObservedRisk:
    """What a row's executions show of its path's risk."""
    return ObservedRisk(row["trials"] - row["successes"], row["trials"])


def _executed(row: SweepRow) -> bool:
    """A solved path whose executions the row records."""
    return row["solved"] and "trials" in row


def risk_summary(rows: list[SweepRow]) -> list[RiskLine]:
    """Per (setup, planner, level), over solved paths with executions and a model bound: the
    observed path failure (mean, median), for a budgeted planner the fraction of paths that
    fail the one-sided binomial test of "failure <= Δ" at 5 %, and the bound's coverage: the
    fraction of paths whose failures do not reject "failure <= risk_bound" at 5 % (the bound
    holds within binomial noise), and the median ratio bound / observed (paths with failures)."""
    out: list[RiskLine] = []
    for (setup, planner, level), group in groups(rows).items():
        paths = [r for r in group if _executed(r) and "risk_bound" in r]
        if not paths:
            continue
        failure = [1 - r["success_rate"] for r in paths]
        line: RiskLine = {
            "setup": setup,
            "planner": planner,
            **level_fields(level),
            "paths": len(paths),
            "mean_failure": float(np.mean(failure)),
            "median_failure": median(failure),
            "bound_holds": float(
                np.mean([not _observed(r).exceeds(r["risk_bound"]) for r in paths])
            ),
            "median_bound_ratio": median(
                [r["risk_bound"] / (1 - r["success_rate"]) for r in paths if _observed(r).failures]
            ),
            "median_length": median([r["length"] for r in paths]),
        }
        budget = line.get("risk")
        if budget is not None:
            line["fail_test"] = float(np.mean([_observed(r).exceeds(budget) for r in paths]))
            line["median_allocated_delta"] = median([r["allocated_delta"] for r in paths])
        out.append(line)
    return sorted(out, key=sort_key)


def _interpolate(x: float, xs: list[float], ys: list[float]) -> float | None:
    """y at x, linear between the first pair of consecutive points that brackets x (None if
    none does)."""
    for k in range(len(xs) - 1):
        x0, x1, y0, y1 = xs[k], xs[k + 1], ys[k], ys[k + 1]
        if min(x0, x1) <= x <= max(x0, x1):
            return float(y0 if x0 == x1 else y0 + (x - x0) / (x1 - x0) * (y1 - y0))
    return None


def matched_lengths(rows: list[SweepRow]) -> list[MatchedLine]:
    """Budgeted paths against the others at equal observed failure, on the pairs that every
    compared group solved (a budget or a small δ leaves the hard pairs unsolved, which would
    bias the medians): per budgeted (planner, Δ) and per-state planner, the δ* whose median
    observed failure is Δ and the per-state median length there (both interpolated linearly
    between the swept deltas); per delta-free planner (e.g. LQG-MP) with mean failure f (the
    average P(fail) a budget bounds), the budgeted median length at Δ = f (interpolated between
    the budgets). Ratios are budgeted / other."""
    by_level: dict[tuple[str, str, LevelKind], dict[float, ByPair]] = defaultdict(dict)
    free: dict[tuple[str, str], ByPair] = {}  # the delta-free planners
    order: dict[tuple[str, str, LevelKind | None], None] = {}  # the groups as first seen
    for (setup, planner, level), group in groups(rows).items():
        solved = {r["pair"]: r for r in group if _executed(r)}
        if level is None:
            free[(setup, planner)] = solved
        else:
            by_level[(setup, planner, level.kind)][level.value] = solved
        order[(setup, planner, None if level is None else level.kind)] = None
    out: list[MatchedLine] = []
    for (setup, name, kind), budgets in by_level.items():
        if kind is not LevelKind.RISK:
            continue
        for other_setup, other, other_kind in order:
            if other_setup != setup or other_kind is LevelKind.RISK:
                continue
            if other_kind is None:
                out += _match_free(setup, name, budgets, other, free[(setup, other)])
            else:
                theirs = by_level[(setup, other, other_kind)]
                out += _match_deltas(setup, name, budgets, other, theirs)
    return out


def _median_failure(by_pair: ByPair, pairs: set[int]) -> float:
    return median([1 - by_pair[p]["success_rate"] for p in pairs])


def _median_length(by_pair: ByPair, pairs: set[int]) -> float:
    return median([by_pair[p]["length"] for p in pairs])


def _match_deltas(
    setup: str, name: str, budgets: dict[float, ByPair], other: str, theirs: dict[float, ByPair]
) -> list[MatchedLine]:
    """Per budget Δ: the per-state planner's δ* whose median failure is Δ, and its median length
    there, on the pairs every group solved."""
    out = []
    deltas = sorted(theirs)
    for risk in sorted(budgets):
        common = set(budgets[risk]).intersection(*(theirs[d] for d in deltas))
        failure = [_median_failure(theirs[d], common) for d in deltas]
        delta = _interpolate(risk, failure, deltas) if common else None
        if delta is None:
            continue
        length = _interpolate(delta, deltas, [_median_length(theirs[d], common) for d in deltas])
        if length is not None:
            mine = _median_length(budgets[risk], common)
            out.append(_match(setup, name, risk, other, delta, len(common), mine, length))
    return out


def _match_free(
    setup: str, name: str, budgets: dict[float, ByPair], other: str, theirs: ByPair
) -> list[MatchedLine]:
    """A delta-free planner with mean failure f against the budgeted median length at Δ = f."""
    risks = sorted(budgets)
    common = set(theirs).intersection(*(budgets[r] for r in risks))
    if not common:
        return []
    failure = float(np.mean([1 - theirs[p]["success_rate"] for p in common]))
    length = _interpolate(failure, risks, [_median_length(budgets[r], common) for r in risks])
    if length is None:
        return []
    theirs_length = _median_length(theirs, common)
    return [_match(setup, name, failure, other, None, len(common), length, theirs_length)]


def _match(
    setup: str,
    budgeted: str,
    risk: float,
    other: str,
    delta: float | None,
    pairs: int,
    length: float,
    other_length: float,
) -> MatchedLine:
    return {
        "setup": setup,
        "budgeted": budgeted,
        "risk": risk,
        "other": other,
        "other_delta": delta,
        "pairs": pairs,
        "budgeted_length": length,
        "other_length": other_length,
        "ratio": length / other_length,
    }


def paired_lengths(rows: list[SweepRow]) -> list[PairedLine]:
    """Each budgeted (planner, Δ) against each delta-free planner on the pairs both solved (the
    hard pairs a budget leaves unsolved would otherwise bias the medians): median length and
    mean and median failure of each, and the median per-pair length ratio budgeted / other."""
    out: list[PairedLine] = []
    grouped = groups([r for r in rows if _executed(r)])
    for (setup, name, level), mine in grouped.items():
        if level is None or level.kind is not LevelKind.RISK:
            continue
        for (other_setup, other, other_level), theirs in grouped.items():
            if other_setup != setup or other_level is not None:
                continue
            by_pair = {r["pair"]: r for r in theirs}
            both = [(r, by_pair[r["pair"]]) for r in mine if r["pair"] in by_pair]
            if not both:
                continue
            out.append(
                {
                    "setup": setup,
                    "budgeted": name,
                    "risk": level.value,
                    "other": other,
                    "pairs": len(both),
                    "budgeted_length": median([a["length"] for a, _ in both]),
                    "other_length": median([b["length"] for _, b in both]),
                    "length_ratio": median([a["length"] / b["length"] for a, b in both]),
                    "budgeted_failure": float(np.mean([1 - a["success_rate"] for a, _ in both])),
                    "other_failure": float(np.mean([1 - b["success_rate"] for _, b in both])),
                    "budgeted_median_failure": median([1 - a["success_rate"] for a, _ in both]),
                    "other_median_failure": median([1 - b["success_rate"] for _, b in both]),
                }
            )
    return out


def risk_tables(lines: list[RiskLine], matched: list[MatchedLine], paired: list[PairedLine]) -> str:
    out = [
        "| setup | planner | δ (or Δ) | paths | mean failure | median failure | fail the test "
        "of failure ≤ Δ | bound holds | median bound / observed | median allocated δ |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in lines:
        fail_test = cell(r.get("fail_test"), ".1f", 100, " %")
        out.append(
            f"| {r['setup']} | {r['planner']} | {level_text(r)} | {r['paths']} | "
            f"{100 * r['mean_failure']:.2f} % | {100 * r['median_failure']:.2f} % | {fail_test} | "
            f"{100 * r['bound_holds']:.1f} % | {cell(r['median_bound_ratio'], '.2f')} | "
            f"{cell(r.get('median_allocated_delta'), '.4f')} |"
        )
    if matched:
        out += [
            "",
            "| setup | budgeted planner | at Δ | against | its δ at equal median failure | "
            "pairs all solved | budgeted median length | its median length | ratio |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for m in matched:
            out.append(
                f"| {m['setup']} | {m['budgeted']} | {m['risk']:.4f} | {m['other']} | "
                f"{cell(m['other_delta'], '.4f')} | {m['pairs']} | {m['budgeted_length']:.2f} | "
                f"{m['other_length']:.2f} | {m['ratio']:.3f} |"
            )
    if paired:
        out += [
            "",
            "| setup | budgeted planner | Δ | against | pairs both solved | budgeted median length "
            "| its median length | median length ratio | budgeted failure: mean, median | its "
            "failure: mean, median |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for p in paired:
            out.append(
                f"| {p['setup']} | {p['budgeted']} | {p['risk']:g} | {p['other']} | "
                f"{p['pairs']} | {p['budgeted_length']:.2f} | {p['other_length']:.2f} | "
                f"{p['length_ratio']:.3f} | {100 * p['budgeted_failure']:.2f} %, "
                f"{100 * p['budgeted_median_failure']:.2f} % | {100 * p['other_failure']:.2f} %, "
                f"{100 * p['other_median_failure']:.2f} % |"
            )
    return "\n".join(out)
