"""`ccgp report DIR`: tables and figures of an experiment's rows (DIR/results.json)."""

from __future__ import annotations

import io
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ccgp_torch.errors import DataError
from ccgp_torch.files import atomic_write_bytes, atomic_write_json, atomic_write_text


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One line per (planner, delta): solved fraction, success rates, lengths, times."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[(row["planner"], row["delta"])].append(row)
    out = []
    for (planner, delta), group in groups.items():
        solved = [r for r in group if r["solved"]]
        success = [r["success_rate"] for r in solved]
        out.append(
            {
                "planner": planner,
                "delta": delta,
                "pairs": len(group),
                "solved": len(solved) / len(group),
                "median_success": float(np.median(success)) if success else float("nan"),
                "mean_success": float(np.mean(success)) if success else float("nan"),
                "median_length": float(np.median([r["length"] for r in solved]))
                if solved
                else float("nan"),
                "median_planning_time_s": _median(
                    [r["planning_time_s"] for r in group if "error" not in r]
                ),
            }
        )
    return sorted(out, key=lambda r: (r["delta"] is not None, r["delta"] or 0.0, r["planner"]))


def _table(summary: list[dict[str, Any]]) -> str:
    lines = [
        "| planner | δ | pairs | solved | median success | mean success | median length (m) "
        "| median planning time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        delta = "—" if r["delta"] is None else f"{r['delta']:g}"
        lines.append(
            f"| {r['planner']} | {delta} | {r['pairs']} | {100 * r['solved']:.0f} % | "
            f"{100 * r['median_success']:.1f} % | {100 * r['mean_success']:.1f} % | "
            f"{r['median_length']:.2f} | {r['median_planning_time_s']:.3f} |"
        )
    return "\n".join(lines)


def success_figure(rows: list[dict[str, Any]]) -> bytes:
    """Box plots of per-path success rates: one panel per delta, a box per planner (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    deltas = sorted({r["delta"] for r in rows if r["delta"] is not None}) or [None]
    planners = list(dict.fromkeys(r["planner"] for r in rows))
    fig, axes = plt.subplots(
        1, len(deltas), figsize=(3.2 * len(deltas) + 1, 3.6), dpi=110, sharey=True, squeeze=False
    )
    for ax, delta in zip(axes[0], deltas, strict=True):
        data = [
            [
                100 * r["success_rate"]
                for r in rows
                if r["planner"] == p and r["solved"] and r["delta"] in (delta, None)
            ]
            for p in planners
        ]
        ax.boxplot([d or [np.nan] for d in data], showmeans=True)
        ax.set_xticks(range(1, len(planners) + 1), planners, rotation=30, ha="right")
        ax.set_title("δ-free" if delta is None else f"δ = {delta:g}")
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("executions without collision (%)")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def write_report(directory: Path, title: str = "Experiment") -> Path:
    """Write DIR/report.md and DIR/success.png from DIR/results.json; returns the report."""
    path = directory / "results.json"
    try:
        rows = json.loads(path.read_text())
    except FileNotFoundError:
        raise DataError(f"{path}: missing; run `ccgp evaluate` first") from None
    except ValueError as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from None
    summary = summarise(rows)
    atomic_write_bytes(directory / "success.png", success_figure(rows))
    atomic_write_json(directory / "summary.json", summary)
    text = "\n".join(
        [
            f"# {title}",
            "",
            "Success = the fraction of executions (noisy robot, Kalman filter, LQR tracker) that "
            "reach the goal without the true state's swept disc touching an obstacle, over the "
            "solved pairs. A pair whose start or goal fails the chance constraint at a δ, or "
            "that is not solved within the time budget, counts as unsolved there. Baselines "
            "that do not use δ (RRT and RRT* with a plain collision check, LQG-MP) appear once.",
            "",
            _table(summary),
            "",
            "![success rates](success.png)",
            "",
        ]
    )
    atomic_write_text(directory / "report.md", text)
    return directory / "report.md"
