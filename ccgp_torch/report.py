"""`ccgp report DIR`: tables and figures of an experiment's rows (DIR/results.json).

Success box plots per delta and planner (the paper's Fig. 3), one line per (setup, planner,
delta) with success, length, planning and edge time (the paper's Table I for a density sweep),
and, when the rows carry calibration records, a reliability diagram of predicted P(d < 0)
against the observed collision frequency at path waypoints, its expected calibration error,
and per-state against path-level failure.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ccgp_torch.errors import DataError
from ccgp_torch.files import atomic_write_bytes, atomic_write_json, atomic_write_text
from ccgp_torch.planning.risk import exceeds_budget
from ccgp_torch.viz.report_figures import (
    box_figure,
    min_distance_figure,
    reliability_figure,
    risk_figure,
    row_level,
)

# Bin edges of predicted P(d < 0) for the reliability diagram: fine near 0, where chance-
# constrained paths live.
CALIBRATION_BINS = (0.0, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0)
MIN_VISITS = 10  # a waypoint's observed frequency counts in per-state figures from this many steps


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


def _cell(value: float | None, spec: str, scale: float = 1.0, unit: str = "") -> str:
    """A table cell: the number in `spec`, or a dash where there is none (NaN, or null read
    back from summary.json)."""
    if value is None or not np.isfinite(value):
        return "—"
    return f"{scale * value:{spec}}{unit}"


def _groups(rows: list[dict[str, Any]]) -> dict[tuple, list[dict[str, Any]]]:
    """Rows by (setup, planner, level): the level is the delta, or a budgeted planner's risk."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[(row.get("setup", "main"), row["planner"], row_level(row))].append(row)
    return groups


def _sort_key(line: dict[str, Any]) -> tuple:
    level = (line.get("risk") is not None, line.get("risk") or line["delta"] or 0.0)
    return (
        line["setup"],
        line["delta"] is not None or line.get("risk") is not None,
        level,
        line["planner"],
    )


def _level_fields(level: tuple[str, float] | None) -> dict[str, float | None]:
    return {
        "delta": level[1] if level and level[0] == "δ" else None,
        "risk": level[1] if level and level[0] == "Δ" else None,
    }


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One line per (setup, planner, level): solved fraction, success, lengths, times."""
    out = []
    for (setup, planner, level), group in _groups(rows).items():
        solved = [r for r in group if r["solved"]]
        success = [r["success_rate"] for r in solved]
        out.append(
            {
                "setup": setup,
                "planner": planner,
                **_level_fields(level),
                "pairs": len(group),
                "solved": len(solved) / len(group),
                "median_success": _median(success),
                "mean_success": float(np.mean(success)) if success else float("nan"),
                "median_length": _median([r["length"] for r in solved]),
                "median_planning_time_s": _median(
                    [r["planning_time_s"] for r in group if "error" not in r]
                ),
                "median_edge_time_ms": _median(
                    [r["edge_time_ms"] for r in group if r.get("edges")]
                ),
            }
        )
    return sorted(out, key=_sort_key)


def _level_text(line: dict[str, Any]) -> str:
    if line.get("risk") is not None:
        return f"Δ = {line['risk']:g}"
    return "—" if line["delta"] is None else f"{line['delta']:g}"


def _table(summary: list[dict[str, Any]]) -> str:
    lines = [
        "| setup | planner | δ (or path budget Δ) | pairs | solved | median success | mean "
        "success | median length (m; arms: rad) | median planning time (s) | median edge time "
        "(ms) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        lines.append(
            f"| {r['setup']} | {r['planner']} | {_level_text(r)} | {r['pairs']} | "
            f"{100 * r['solved']:.0f} % | {_cell(r['median_success'], '.1f', 100, ' %')} | "
            f"{_cell(r['mean_success'], '.1f', 100, ' %')} | {_cell(r['median_length'], '.2f')} | "
            f"{_cell(r['median_planning_time_s'], '.3f')} | "
            f"{_cell(r['median_edge_time_ms'], '.3f')} |"
        )
    return "\n".join(lines)


# --------------------------------------------------------------------------- calibration
def reliability(rows: list[dict[str, Any]], key: str = "predicted") -> dict[str, Any]:
    """Predicted P(d < 0) against the observed collision frequency, pooled over waypoints.

    Every step of every execution is one Bernoulli observation at the waypoint it tracked; the
    GP predicts its probability for that waypoint (`key` "predicted"), or the largest along
    the step's nominal segment ("predicted_step": what the validator certifies for the step).
    Bins of predicted probability hold the visit-weighted mean prediction and the observed
    frequency; ECE is their visit-weighted mean absolute difference.
    """
    p = np.concatenate([r["calibration"][key] for r in rows])
    visits = np.concatenate([r["calibration"]["visits"] for r in rows]).astype(float)
    hits = np.concatenate([r["calibration"]["hits"] for r in rows]).astype(float)
    which = np.clip(np.digitize(p, CALIBRATION_BINS[1:-1]), 0, len(CALIBRATION_BINS) - 2)
    bins = []
    for b in range(len(CALIBRATION_BINS) - 1):
        n = visits[which == b].sum()
        if n > 0:
            bins.append(
                {
                    "low": CALIBRATION_BINS[b],
                    "high": CALIBRATION_BINS[b + 1],
                    "visits": int(n),
                    "predicted": float((p * visits)[which == b].sum() / n),
                    "observed": float(hits[which == b].sum() / n),
                }
            )
    total = sum(b["visits"] for b in bins)
    ece = sum(b["visits"] / total * abs(b["predicted"] - b["observed"]) for b in bins)
    return {"bins": bins, "ece": float(ece), "visits": int(total)}


def _prediction_key(rows: list[dict[str, Any]]) -> str:
    """The step's prediction where every row has it (results from before it: the waypoint's)."""
    steps = all("predicted_step" in r["calibration"] for r in rows)
    return "predicted_step" if steps else "predicted"


ECE_RESAMPLES = 200


def _ece_interval(rows: list[dict[str, Any]]) -> list[float]:
    """The ECE's 5-95 % interval over resamples of the paths (with replacement; fixed seed):
    its sampling error, where a path's steps are not independent of each other."""
    rng = np.random.default_rng(0)
    key = _prediction_key(rows)
    draws = [
        reliability([rows[i] for i in rng.integers(0, len(rows), len(rows))], key)["ece"]
        for _ in range(ECE_RESAMPLES)
    ]
    return [float(np.quantile(draws, 0.05)), float(np.quantile(draws, 0.95))]


def state_vs_path(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (setup, planner, delta): the worst state's predicted and observed failure vs the path's.

    A chance constraint bounds each state's P(d < 0); the path fails if any state does, so its
    failure rate (1 - success) is larger. Per-state figures use waypoints with >= MIN_VISITS steps.
    """
    out = []
    for (setup, planner, level), group in _groups(rows).items():
        cal = [r for r in group if "calibration" in r]
        if not cal:
            continue
        worst_pred, worst_obs = [], []
        for r in cal:
            c = r["calibration"]
            visits, hits = np.asarray(c["visits"]), np.asarray(c["hits"])
            seen = visits >= MIN_VISITS
            worst_pred.append(float(np.max(c["predicted"])))
            worst_obs.append(float((hits[seen] / visits[seen]).max()) if seen.any() else 0.0)
        out.append(
            {
                "setup": setup,
                "planner": planner,
                **_level_fields(level),
                "paths": len(cal),
                "median_worst_predicted": _median(worst_pred),
                "median_worst_observed": _median(worst_obs),
                "mean_path_failure": float(np.mean([1 - r["success_rate"] for r in cal])),
                "ece": reliability(cal, _prediction_key(cal))["ece"],
                "ece_interval": _ece_interval(cal),
                "ece_waypoint": reliability(cal)["ece"],
            }
        )
    return sorted(out, key=_sort_key)


def _calibration_table(lines: list[dict[str, Any]]) -> str:
    out = [
        "| setup | planner | δ | paths | worst state: predicted P(d<0) | worst state: observed "
        "| path failure (1 − success) | ECE | ECE 90 % interval | ECE (waypoint) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in lines:
        low, high = r["ece_interval"]
        out.append(
            f"| {r['setup']} | {r['planner']} | {_level_text(r)} | {r['paths']} | "
            f"{100 * r['median_worst_predicted']:.2f} % | {100 * r['median_worst_observed']:.2f} % "
            f"| {100 * r['mean_path_failure']:.1f} % | {100 * r['ece']:.2f} % | "
            f"{100 * low:.2f}-{100 * high:.2f} % | {100 * r['ece_waypoint']:.2f} % |"
        )
    return "\n".join(out)


# --------------------------------------------------------------------------- path risk
def _failures(row: dict[str, Any]) -> int:
    return row["trials"] - row["successes"]


def _executed(row: dict[str, Any]) -> bool:
    """A solved path whose executions the row records."""
    return row["solved"] and "trials" in row


def risk_summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (setup, planner, level), over solved paths with executions and a model bound: the
    observed path failure (mean, median), for a budgeted planner the fraction of paths that
    fail the one-sided binomial test of "failure <= Δ" at 5 %, and the bound's coverage: the
    fraction of paths whose failures do not reject "failure <= risk_bound" at 5 % (the bound
    holds within binomial noise), and the median ratio bound / observed (paths with failures)."""
    out = []
    for (setup, planner, level), group in _groups(rows).items():
        paths = [r for r in group if _executed(r) and "risk_bound" in r]
        if not paths:
            continue
        failure = [1 - r["success_rate"] for r in paths]
        line = {
            "setup": setup,
            "planner": planner,
            **_level_fields(level),
            "paths": len(paths),
            "mean_failure": float(np.mean(failure)),
            "median_failure": _median(failure),
            "bound_holds": float(
                np.mean(
                    [not exceeds_budget(_failures(r), r["trials"], r["risk_bound"]) for r in paths]
                )
            ),
            "median_bound_ratio": _median(
                [r["risk_bound"] / (1 - r["success_rate"]) for r in paths if _failures(r)]
            ),
            "median_length": _median([r["length"] for r in paths]),
        }
        if line["risk"] is not None:
            line["fail_test"] = float(
                np.mean([exceeds_budget(_failures(r), r["trials"], line["risk"]) for r in paths])
            )
            line["median_allocated_delta"] = _median([r["allocated_delta"] for r in paths])
        out.append(line)
    return sorted(out, key=_sort_key)


def _interpolate(x: float, xs: list[float], ys: list[float]) -> float | None:
    """y at x, linear between the first pair of consecutive points that brackets x (None if
    none does)."""
    for k in range(len(xs) - 1):
        x0, x1, y0, y1 = xs[k], xs[k + 1], ys[k], ys[k + 1]
        if min(x0, x1) <= x <= max(x0, x1):
            return float(y0 if x0 == x1 else y0 + (x - x0) / (x1 - x0) * (y1 - y0))
    return None


def matched_lengths(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Budgeted paths against the others at equal observed failure, on the pairs that every
    compared group solved (a budget or a small δ leaves the hard pairs unsolved, which would
    bias the medians): per budgeted (planner, Δ) and per-state planner, the δ* whose median
    observed failure is Δ and the per-state median length there (both interpolated linearly
    between the swept deltas); per delta-free planner (e.g. LQG-MP) with mean failure f (the
    average P(fail) a budget bounds), the budgeted median length at Δ = f (interpolated between
    the budgets). Ratios are budgeted / other."""
    levels: dict[tuple, dict[float | None, dict[int, dict]]] = defaultdict(dict)
    for (setup, planner, level), group in _groups(rows).items():
        solved = {r["pair"]: r for r in group if _executed(r)}
        kind = None if level is None else level[0]
        levels[(setup, planner, kind)][None if level is None else level[1]] = solved

    def median_of(by_pair: dict[int, dict], pairs: set[int], key: str) -> float:
        return _median([by_pair[p][key] if key == "length" else 1 - by_pair[p]["success_rate"]
                        for p in pairs])  # fmt: skip

    out = []
    for (setup, name, kind), budgets in levels.items():
        if kind != "Δ":
            continue
        risks = sorted(budgets)
        for (other_setup, other, other_kind), theirs in levels.items():
            if other_setup != setup or other_kind == "Δ":
                continue
            if other_kind == "δ":
                deltas = sorted(theirs)
                for risk in risks:
                    common = set(budgets[risk]).intersection(*(theirs[d] for d in deltas))
                    failure = [median_of(theirs[d], common, "failure") for d in deltas]
                    delta = _interpolate(risk, failure, deltas) if common else None
                    if delta is None:
                        continue
                    length = _interpolate(
                        delta, deltas, [median_of(theirs[d], common, "length") for d in deltas]
                    )
                    mine = median_of(budgets[risk], common, "length")
                    out.append(_match(setup, name, risk, other, delta, len(common), mine, length))
            else:
                common = set(theirs[None]).intersection(*(budgets[r] for r in risks))
                if not common:
                    continue
                failure = float(np.mean([1 - theirs[None][p]["success_rate"] for p in common]))
                lengths = [median_of(budgets[r], common, "length") for r in risks]
                length = _interpolate(failure, risks, lengths)
                if length is not None:
                    theirs_length = median_of(theirs[None], common, "length")
                    out.append(
                        _match(
                            setup, name, failure, other, None, len(common), length, theirs_length
                        )
                    )
    return out


def _match(setup, budgeted, risk, other, delta, pairs, length, other_length) -> dict[str, Any]:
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


def paired_lengths(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each budgeted (planner, Δ) against each delta-free planner on the pairs both solved (the
    hard pairs a budget leaves unsolved would otherwise bias the medians): median length and
    mean and median failure of each, and the median per-pair length ratio budgeted / other."""
    out = []
    groups = _groups([r for r in rows if _executed(r)])
    for (setup, name, level), mine in groups.items():
        if level is None or level[0] != "Δ":
            continue
        for (other_setup, other, other_level), theirs in groups.items():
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
                    "risk": level[1],
                    "other": other,
                    "pairs": len(both),
                    "budgeted_length": _median([a["length"] for a, _ in both]),
                    "other_length": _median([b["length"] for _, b in both]),
                    "length_ratio": _median([a["length"] / b["length"] for a, b in both]),
                    "budgeted_failure": float(np.mean([1 - a["success_rate"] for a, _ in both])),
                    "other_failure": float(np.mean([1 - b["success_rate"] for _, b in both])),
                    "budgeted_median_failure": _median([1 - a["success_rate"] for a, _ in both]),
                    "other_median_failure": _median([1 - b["success_rate"] for _, b in both]),
                }
            )
    return out


def _risk_tables(
    lines: list[dict[str, Any]], matched: list[dict[str, Any]], paired: list[dict[str, Any]]
) -> str:
    out = [
        "| setup | planner | δ (or Δ) | paths | mean failure | median failure | fail the test "
        "of failure ≤ Δ | bound holds | median bound / observed | median allocated δ |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in lines:
        fail_test = _cell(r.get("fail_test"), ".1f", 100, " %")
        out.append(
            f"| {r['setup']} | {r['planner']} | {_level_text(r)} | {r['paths']} | "
            f"{100 * r['mean_failure']:.2f} % | {100 * r['median_failure']:.2f} % | {fail_test} | "
            f"{100 * r['bound_holds']:.1f} % | {_cell(r['median_bound_ratio'], '.2f')} | "
            f"{_cell(r.get('median_allocated_delta'), '.4f')} |"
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
                f"{_cell(m['other_delta'], '.4f')} | {m['pairs']} | {m['budgeted_length']:.2f} | "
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
        for m in paired:
            out.append(
                f"| {m['setup']} | {m['budgeted']} | {m['risk']:g} | {m['other']} | "
                f"{m['pairs']} | {m['budgeted_length']:.2f} | {m['other_length']:.2f} | "
                f"{m['length_ratio']:.3f} | {100 * m['budgeted_failure']:.2f} %, "
                f"{100 * m['budgeted_median_failure']:.2f} % | {100 * m['other_failure']:.2f} %, "
                f"{100 * m['other_median_failure']:.2f} % |"
            )
    return "\n".join(out)


# --------------------------------------------------------------------------- the report
def read_rows(path: Path) -> list[dict[str, Any]]:
    """An experiment's results.json, or a DataError naming it."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise DataError(f"{path}: missing; run `ccgp evaluate` first") from None
    except ValueError as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from None


def write_report(directory: Path, title: str = "Experiment") -> Path:
    """Write DIR/report.md, DIR/summary.json and the figures from DIR/results.json."""
    rows = read_rows(directory / "results.json")
    summary = {"lines": summarise(rows)}
    atomic_write_bytes(directory / "success.png", box_figure(rows))
    lengths = box_figure(rows, "length", 1.0, "path length (m; an arm's: rad)")
    atomic_write_bytes(directory / "lengths.png", lengths)
    text = [
        f"# {title}",
        "",
        "Success = the fraction of executions (noisy robot, Kalman filter, LQR tracker) that "
        "reach the goal without the robot touching an obstacle along its true trajectory, over the "
        "solved pairs. A pair whose start or goal fails the chance constraint at a δ, or "
        "that is not solved within the time budget, counts as unsolved there. Baselines "
        "that do not use δ (RRT and RRT* with a plain collision check, LQG-MP) appear once. "
        "Edge time is the validator's own wall time per edge checked.",
        "",
        _table(summary["lines"]),
        "",
        "![success rates](success.png)",
        "",
        "![path lengths](lengths.png)",
        "",
    ]
    with_distances = [r for r in rows if "min_distances" in r]
    if with_distances:
        atomic_write_bytes(
            directory / "min_distance.png", min_distance_figure(_groups(with_distances))
        )
        text += ["![minimum distances](min_distance.png)", ""]
    calibrated = [r for r in rows if "calibration" in r]
    if calibrated:
        per_setup = {}
        for setup in dict.fromkeys(r.get("setup", "main") for r in calibrated):
            group = [r for r in calibrated if r.get("setup", "main") == setup]
            per_setup[setup] = reliability(group, _prediction_key(group))
        summary["reliability"] = per_setup
        summary["state_vs_path"] = state_vs_path(calibrated)
        atomic_write_bytes(directory / "reliability.png", reliability_figure(per_setup))
        text += [
            "## Calibration",
            "",
            "Every step of every execution is one observation at the waypoint it tracked: did "
            "the robot collide anywhere on the segment it moved along during the step (the "
            "event an execution counts)? The model's prediction for the step is its largest "
            "P(d < 0) along the step's nominal segment, from the previous waypoint to this one "
            "(what the validator certifies there); ECE (waypoint) takes P(d < 0) at the "
            "waypoint alone, which misses what the nominal step passes on its way. The "
            "diagram pools all solved paths of a setup; ECE is the visit-weighted mean gap "
            "between predicted and observed per bin, and its interval the 5-95 % range over "
            "resamples of the paths.",
            "",
            "![reliability diagram](reliability.png)",
            "",
            _calibration_table(summary["state_vs_path"]),
            "",
        ]
    lines = risk_summary(rows)
    if any(line["risk"] is not None for line in lines):
        summary["risk"] = lines
        summary["matched_lengths"] = matched_lengths(rows)
        summary["paired_lengths"] = paired_lengths(rows)
        atomic_write_bytes(directory / "risk.png", risk_figure(rows))
        text += [
            "## Path risk",
            "",
            "A budgeted planner plans to the path's collision budget Δ (risk allocation on the "
            "model's bound, ccgp_torch/budget.py). Failure = 1 − success of a path's "
            "executions. A path fails the test of failure ≤ Δ when its failures reject it at "
            "the 5 % level (one-sided binomial). The bound holds on a path when its failures do "
            "not reject failure ≤ risk_bound at 5 %. The second table compares paths at equal "
            "observed failure (interpolated between the swept levels), the third the budgeted "
            "paths with the δ-free planners' on the pairs both solved.",
            "",
            "![path risk](risk.png)",
            "",
            _risk_tables(lines, summary["matched_lengths"], summary["paired_lengths"]),
            "",
        ]
    atomic_write_json(directory / "summary.json", summary)
    atomic_write_text(directory / "report.md", "\n".join(text))
    return directory / "report.md"
