"""`ccgp report DIR`: tables and figures of an experiment's rows (DIR/results.json).

Success box plots per delta and planner (the paper's Fig. 3), one line per (setup, planner,
delta) with success, length, planning and edge time (the paper's Table I for a density sweep),
and, when the rows carry calibration records, a reliability diagram of predicted P(d < 0)
against the observed collision frequency at path waypoints, its expected calibration error,
and per-state against path-level failure.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TypedDict

import numpy as np

from ccgp_torch.errors import DataError
from ccgp_torch.files import atomic_write_bytes, atomic_write_json, atomic_write_text
from ccgp_torch.planning.records import SweepRow
from ccgp_torch.report_risk import (
    MatchedLine,
    PairedLine,
    RiskLine,
    matched_lengths,
    paired_lengths,
    risk_summary,
    risk_tables,
)
from ccgp_torch.report_tables import (
    CalibrationLine,
    Reliability,
    ReliabilityBin,
    SummaryLine,
    cell,
    groups,
    level_fields,
    level_text,
    median,
    sort_key,
)
from ccgp_torch.viz.report_figures import (
    box_figure,
    min_distance_figure,
    reliability_figure,
    risk_figure,
)

# Bin edges of predicted P(d < 0) for the reliability diagram: fine near 0, where chance-
# constrained paths live.
CALIBRATION_BINS = (0.0, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0)
MIN_VISITS = 10  # a waypoint's observed frequency counts in per-state figures from this many steps


class ReportSummary(TypedDict, total=False):
    """summary.json: the tables' lines, and the calibration and path-risk parts where the rows
    carry them."""

    lines: list[SummaryLine]
    reliability: dict[str, Reliability]
    state_vs_path: list[CalibrationLine]
    risk: list[RiskLine]
    matched_lengths: list[MatchedLine]
    paired_lengths: list[PairedLine]


def summarise(rows: list[SweepRow]) -> list[SummaryLine]:
    """One line per (setup, planner, level): solved fraction, success, lengths, times."""
    out: list[SummaryLine] = []
    for (setup, planner, level), group in groups(rows).items():
        solved = [r for r in group if r["solved"]]
        success = [r["success_rate"] for r in solved]
        out.append(
            {
                "setup": setup,
                "planner": planner,
                **level_fields(level),
                "pairs": len(group),
                "solved": len(solved) / len(group),
                "median_success": median(success),
                "mean_success": float(np.mean(success)) if success else float("nan"),
                "median_length": median([r["length"] for r in solved]),
                "median_planning_time_s": median(
                    [r["planning_time_s"] for r in group if "error" not in r]
                ),
                "median_edge_time_ms": median([r["edge_time_ms"] for r in group if r.get("edges")]),
            }
        )
    return sorted(out, key=sort_key)


def _table(summary: list[SummaryLine]) -> str:
    lines = [
        "| setup | planner | δ (or path budget Δ) | pairs | solved | median success | mean "
        "success | median length (m; arms: rad) | median planning time (s) | median edge time "
        "(ms) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        lines.append(
            f"| {r['setup']} | {r['planner']} | {level_text(r)} | {r['pairs']} | "
            f"{100 * r['solved']:.0f} % | {cell(r['median_success'], '.1f', 100, ' %')} | "
            f"{cell(r['mean_success'], '.1f', 100, ' %')} | {cell(r['median_length'], '.2f')} | "
            f"{cell(r['median_planning_time_s'], '.3f')} | "
            f"{cell(r['median_edge_time_ms'], '.3f')} |"
        )
    return "\n".join(lines)


# --------------------------------------------------------------------------- calibration
def reliability(rows: list[SweepRow], key: str = "predicted") -> Reliability:
    """Predicted P(d < 0) against the observed collision frequency, pooled over waypoints.

    Every step of every execution is one Bernoulli observation at the waypoint it tracked; the
    GP predicts its probability for that waypoint (`key` "predicted"), or the largest along
    the step's nominal segment ("predicted_step": what the validator certifies for the step).
    Bins of predicted probability hold the visit-weighted mean prediction and the observed
    frequency; ECE is their visit-weighted mean absolute difference.
    """
    p = np.concatenate([r["calibration"][key] for r in rows])  # type: ignore[literal-required]
    visits = np.concatenate([r["calibration"]["visits"] for r in rows]).astype(float)
    hits = np.concatenate([r["calibration"]["hits"] for r in rows]).astype(float)
    which = np.clip(np.digitize(p, CALIBRATION_BINS[1:-1]), 0, len(CALIBRATION_BINS) - 2)
    bins: list[ReliabilityBin] = []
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


def _prediction_key(rows: list[SweepRow]) -> str:
    """The step's prediction where every row has it (results from before it: the waypoint's)."""
    steps = all("predicted_step" in r["calibration"] for r in rows)
    return "predicted_step" if steps else "predicted"


ECE_RESAMPLES = 200


def _ece_interval(rows: list[SweepRow]) -> list[float]:
    """The ECE's 5-95 % interval over resamples of the paths (with replacement; fixed seed):
    its sampling error, where a path's steps are not independent of each other."""
    rng = np.random.default_rng(0)
    key = _prediction_key(rows)
    draws = [
        reliability([rows[i] for i in rng.integers(0, len(rows), len(rows))], key)["ece"]
        for _ in range(ECE_RESAMPLES)
    ]
    return [float(np.quantile(draws, 0.05)), float(np.quantile(draws, 0.95))]


def state_vs_path(rows: list[SweepRow]) -> list[CalibrationLine]:
    """Per (setup, planner, delta): the worst state's predicted and observed failure vs the path's.

    A chance constraint bounds each state's P(d < 0); the path fails if any state does, so its
    failure rate (1 - success) is larger. Per-state figures use waypoints with >= MIN_VISITS steps.
    """
    out: list[CalibrationLine] = []
    for (setup, planner, level), group in groups(rows).items():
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
                **level_fields(level),
                "paths": len(cal),
                "median_worst_predicted": median(worst_pred),
                "median_worst_observed": median(worst_obs),
                "mean_path_failure": float(np.mean([1 - r["success_rate"] for r in cal])),
                "ece": reliability(cal, _prediction_key(cal))["ece"],
                "ece_interval": _ece_interval(cal),
                "ece_waypoint": reliability(cal)["ece"],
            }
        )
    return sorted(out, key=sort_key)


def _calibration_table(lines: list[CalibrationLine]) -> str:
    out = [
        "| setup | planner | δ | paths | worst state: predicted P(d<0) | worst state: observed "
        "| path failure (1 − success) | ECE | ECE 90 % interval | ECE (waypoint) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in lines:
        low, high = r["ece_interval"]
        out.append(
            f"| {r['setup']} | {r['planner']} | {level_text(r)} | {r['paths']} | "
            f"{100 * r['median_worst_predicted']:.2f} % | {100 * r['median_worst_observed']:.2f} % "
            f"| {100 * r['mean_path_failure']:.1f} % | {100 * r['ece']:.2f} % | "
            f"{100 * low:.2f}-{100 * high:.2f} % | {100 * r['ece_waypoint']:.2f} % |"
        )
    return "\n".join(out)


# --------------------------------------------------------------------------- the report
def read_rows(path: Path) -> list[SweepRow]:
    """An experiment's results.json, or a DataError naming it."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise DataError(f"{path}: missing; run `ccgp evaluate` first") from None
    except ValueError as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from None


def _calibration_section(
    directory: Path, calibrated: list[SweepRow], summary: ReportSummary
) -> list[str]:
    """The report's calibration section (and its figure and summary entries) for the rows
    that carry calibration records."""
    per_setup = {}
    for setup in dict.fromkeys(r.get("setup", "main") for r in calibrated):
        group = [r for r in calibrated if r.get("setup", "main") == setup]
        per_setup[setup] = reliability(group, _prediction_key(group))
    summary["reliability"] = per_setup
    summary["state_vs_path"] = state_vs_path(calibrated)
    atomic_write_bytes(directory / "reliability.png", reliability_figure(per_setup))
    return [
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


def write_report(directory: Path, title: str = "Experiment") -> Path:
    """Write DIR/report.md, DIR/summary.json and the figures from DIR/results.json."""
    rows = read_rows(directory / "results.json")
    summary: ReportSummary = {"lines": summarise(rows)}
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
            directory / "min_distance.png", min_distance_figure(groups(with_distances))
        )
        text += ["![minimum distances](min_distance.png)", ""]
    calibrated = [r for r in rows if "calibration" in r]
    if calibrated:
        text += _calibration_section(directory, calibrated, summary)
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
            "model's bound, ccgp_torch/planning/budget.py). Failure = 1 − success of a path's "
            "executions. A path fails the test of failure ≤ Δ when its failures reject it at "
            "the 5 % level (one-sided binomial). The bound holds on a path when its failures do "
            "not reject failure ≤ risk_bound at 5 %. The second table compares paths at equal "
            "observed failure (interpolated between the swept levels), the third the budgeted "
            "paths with the δ-free planners' on the pairs both solved.",
            "",
            "![path risk](risk.png)",
            "",
            risk_tables(lines, summary["matched_lengths"], summary["paired_lengths"]),
            "",
        ]
    atomic_write_json(directory / "summary.json", summary)
    atomic_write_text(directory / "report.md", "\n".join(text))
    return directory / "report.md"
