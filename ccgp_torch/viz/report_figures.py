"""The figures of an experiment's report (`ccgp report`): PNG bytes from a sweep's rows."""

from __future__ import annotations

import io
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from ccgp_torch.planning.records import Level, SweepRow, row_level
from ccgp_torch.report_tables import Reliability


def _figure_bytes(fig: Any) -> bytes:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def box_figure(
    rows: list[SweepRow],
    key: Literal["success_rate", "length"] = "success_rate",
    scale: float = 100.0,
    ylabel: str = "executions without collision (%)",
) -> bytes:
    """Box plots of a per-path value (success rate by default) over the solved pairs: a panel
    per level (delta, or a budgeted planner's risk), a box per (setup,) planner (PNG)."""
    plt = _pyplot()
    found = {level for r in rows if (level := row_level(r)) is not None}
    levels: list[Level | None] = [*sorted(found)] or [None]
    setups = list(dict.fromkeys(r.get("setup", "main") for r in rows))
    planners = list(dict.fromkeys(r["planner"] for r in rows))
    boxes = [(s, p) for s in setups for p in planners]
    labels = [
        p if len(setups) == 1 else (s if len(planners) == 1 else f"{s} {p}") for s, p in boxes
    ]
    width = 3.2 * len(levels) + 0.25 * len(boxes) * len(levels)
    fig, axes = plt.subplots(
        1, len(levels), figsize=(width, 3.8), dpi=110, sharey=True, squeeze=False
    )
    for ax, level in zip(axes[0], levels, strict=True):
        data = [
            [
                scale * r[key]
                for r in rows
                if (r.get("setup", "main"), r["planner"]) == box
                and r["solved"]
                and row_level(r) in (level, None)
            ]
            for box in boxes
        ]
        ax.boxplot([d or [np.nan] for d in data], showmeans=True)
        ax.set_xticks(range(1, len(boxes) + 1), labels, rotation=30, ha="right")
        ax.set_title("δ-free" if level is None else str(level))
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    return _figure_bytes(fig)


def reliability_figure(per_setup: Mapping[str, Reliability]) -> bytes:
    """Reliability diagram: observed frequency vs predicted P(d < 0), one line per setup."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(4.8, 4.4), dpi=110)
    top = 0.0
    for setup, rel in per_setup.items():
        pred = [b["predicted"] for b in rel["bins"]]
        obs = [b["observed"] for b in rel["bins"]]
        top = max(top, *pred, *obs)
        ax.plot(pred, obs, "o-", label=f"{setup} (ECE {100 * rel['ece']:.2f} %)")
    ax.plot([0, top], [0, top], "k--", lw=1, label="perfect calibration")
    ax.set_xlabel("predicted P(d < 0) at a waypoint")
    ax.set_ylabel("observed frequency of d < 0")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _figure_bytes(fig)


def min_distance_figure(groups: dict[tuple[str, str, Level | None], list[SweepRow]]) -> bytes:
    """Histograms of the executions' minimum signed distance, one per (setup, planner, delta)
    group of rows."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=110)
    for (setup, planner, level), group in groups.items():
        values = np.concatenate([r["min_distances"] for r in group if "min_distances" in r])
        label = f"{planner}" + ("" if level is None else f", {str(level)}")
        label += f": {100 * np.mean(values < 0):.1f} % below 0"
        ax.hist(values, bins=40, alpha=0.5, label=label if setup == "main" else f"{setup} {label}")
    ax.axvline(0.0, color="k", lw=1)
    ax.set_xlabel("minimum signed distance of an execution (m)")
    ax.set_ylabel("executions")
    ax.legend(fontsize=8)
    return _figure_bytes(fig)


def risk_figure(rows: list[SweepRow]) -> bytes:
    """Two panels: each budgeted path's observed failure against its budget Δ (the line y = Δ
    drawn), and every path's model bound against its observed failure (y = x drawn)."""
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(9.6, 4.2), dpi=110)
    budgeted = [r for r in rows if r.get("risk") is not None and "success_rate" in r]
    for planner in dict.fromkeys(r["planner"] for r in budgeted):
        mine = [r for r in budgeted if r["planner"] == planner]
        risks = np.array([r["risk"] for r in mine])
        jitter = np.exp(np.random.default_rng(0).uniform(-0.08, 0.08, len(mine)))
        left.scatter(
            risks * jitter, [1 - r["success_rate"] for r in mine], s=6, alpha=0.4, label=planner
        )
        levels = sorted(set(risks))
        means = [np.mean([1 - r["success_rate"] for r in mine if r["risk"] == x]) for x in levels]
        left.plot(levels, means, "o-", lw=1.5, label=f"{planner}: mean")
    if budgeted:
        top = max(risk for r in budgeted if (risk := r.get("risk")) is not None)
        left.plot([0, top], [0, top], "k--", lw=1, label="y = Δ")
    left.set_xlabel("path budget Δ")
    left.set_ylabel("observed path failure (1 − success)")
    left.legend(fontsize=7)
    left.grid(alpha=0.3)
    bounded = [r for r in rows if r.get("risk_bound") is not None and "success_rate" in r]
    for planner in dict.fromkeys(r["planner"] for r in bounded):
        mine = [r for r in bounded if r["planner"] == planner]
        observed = np.array([1 - r["success_rate"] for r in mine])
        right.scatter(
            np.maximum(observed, 1e-4),
            [max(r["risk_bound"], 1e-4) for r in mine],
            s=6,
            alpha=0.4,
            label=planner,
        )
    right.plot([1e-4, 1], [1e-4, 1], "k--", lw=1, label="bound = observed")
    right.set_xscale("log")
    right.set_yscale("log")
    right.set_xlabel("observed path failure (0 drawn at 1e-4)")
    right.set_ylabel("model's risk bound")
    right.legend(fontsize=7)
    right.grid(alpha=0.3)
    return _figure_bytes(fig)
