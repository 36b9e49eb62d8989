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
from ccgp_torch.viz.report_figures import box_figure, min_distance_figure, reliability_figure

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
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[(row.get("setup", "main"), row["planner"], row["delta"])].append(row)
    return groups


def _sort_key(line: dict[str, Any]) -> tuple:
    return (line["setup"], line["delta"] is not None, line["delta"] or 0.0, line["planner"])


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One line per (setup, planner, delta): solved fraction, success, lengths, times."""
    out = []
    for (setup, planner, delta), group in _groups(rows).items():
        solved = [r for r in group if r["solved"]]
        success = [r["success_rate"] for r in solved]
        out.append(
            {
                "setup": setup,
                "planner": planner,
                "delta": delta,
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


def _delta_text(delta: float | None) -> str:
    return "—" if delta is None else f"{delta:g}"


def _table(summary: list[dict[str, Any]]) -> str:
    lines = [
        "| setup | planner | δ | pairs | solved | median success | mean success "
        "| median length (m; arms: rad) | median planning time (s) | median edge time (ms) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        lines.append(
            f"| {r['setup']} | {r['planner']} | {_delta_text(r['delta'])} | {r['pairs']} | "
            f"{100 * r['solved']:.0f} % | {_cell(r['median_success'], '.1f', 100, ' %')} | "
            f"{_cell(r['mean_success'], '.1f', 100, ' %')} | {_cell(r['median_length'], '.2f')} | "
            f"{_cell(r['median_planning_time_s'], '.3f')} | "
            f"{_cell(r['median_edge_time_ms'], '.3f')} |"
        )
    return "\n".join(lines)


# --------------------------------------------------------------------------- calibration
def reliability(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Predicted P(d < 0) against the observed collision frequency, pooled over waypoints.

    Every step of every execution is one Bernoulli observation at the waypoint it tracked; the
    GP predicts its probability for that waypoint. Bins of predicted probability hold the
    visit-weighted mean prediction and the observed frequency; ECE is their visit-weighted
    mean absolute difference.
    """
    p = np.concatenate([r["calibration"]["predicted"] for r in rows])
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


def state_vs_path(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (setup, planner, delta): the worst state's predicted and observed failure vs the path's.

    A chance constraint bounds each state's P(d < 0); the path fails if any state does, so its
    failure rate (1 - success) is larger. Per-state figures use waypoints with >= MIN_VISITS steps.
    """
    out = []
    for (setup, planner, delta), group in _groups(rows).items():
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
                "delta": delta,
                "paths": len(cal),
                "median_worst_predicted": _median(worst_pred),
                "median_worst_observed": _median(worst_obs),
                "mean_path_failure": float(np.mean([1 - r["success_rate"] for r in cal])),
                "ece": reliability(cal)["ece"],
            }
        )
    return sorted(out, key=_sort_key)


def _calibration_table(lines: list[dict[str, Any]]) -> str:
    out = [
        "| setup | planner | δ | paths | worst state: predicted P(d<0) | worst state: observed "
        "| path failure (1 − success) | ECE |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in lines:
        out.append(
            f"| {r['setup']} | {r['planner']} | {_delta_text(r['delta'])} | {r['paths']} | "
            f"{100 * r['median_worst_predicted']:.2f} % | {100 * r['median_worst_observed']:.2f} % "
            f"| {100 * r['mean_path_failure']:.1f} % | {100 * r['ece']:.2f} % |"
        )
    return "\n".join(out)


# --------------------------------------------------------------------------- the report
def write_report(directory: Path, title: str = "Experiment") -> Path:
    """Write DIR/report.md, DIR/summary.json and the figures from DIR/results.json."""
    path = directory / "results.json"
    try:
        rows = json.loads(path.read_text())
    except FileNotFoundError:
        raise DataError(f"{path}: missing; run `ccgp evaluate` first") from None
    except ValueError as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from None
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
        per_setup = {
            setup: reliability([r for r in calibrated if r.get("setup", "main") == setup])
            for setup in dict.fromkeys(r.get("setup", "main") for r in calibrated)
        }
        summary["reliability"] = per_setup
        summary["state_vs_path"] = state_vs_path(calibrated)
        atomic_write_bytes(directory / "reliability.png", reliability_figure(per_setup))
        text += [
            "## Calibration",
            "",
            "Every step of every execution is one observation at the waypoint it tracked: did "
            "the robot collide anywhere on the segment it moved along during the step (the "
            "event an execution counts)? The GP predicts P(d < 0) for the waypoint (of its "
            "label's event: the step's end state, or, with `label: swept`, the step's "
            "segment). The diagram pools all solved paths of a setup; ECE is the "
            "visit-weighted mean gap between predicted and observed per bin.",
            "",
            "![reliability diagram](reliability.png)",
            "",
            _calibration_table(summary["state_vs_path"]),
            "",
        ]
    atomic_write_json(directory / "summary.json", summary)
    atomic_write_text(directory / "report.md", "\n".join(text))
    return directory / "report.md"
