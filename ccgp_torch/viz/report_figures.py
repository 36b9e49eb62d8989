"""The figures of an experiment's report (`ccgp report`): PNG bytes from a sweep's rows."""

from __future__ import annotations

import io
from typing import Any

import numpy as np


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
    rows: list[dict[str, Any]],
    key: str = "success_rate",
    scale: float = 100.0,
    ylabel: str = "executions without collision (%)",
) -> bytes:
    """Box plots of a per-path value (success rate by default) over the solved pairs: a panel
    per delta, a box per (setup,) planner (PNG)."""
    plt = _pyplot()
    deltas = sorted({r["delta"] for r in rows if r["delta"] is not None}) or [None]
    setups = list(dict.fromkeys(r.get("setup", "main") for r in rows))
    planners = list(dict.fromkeys(r["planner"] for r in rows))
    boxes = [(s, p) for s in setups for p in planners]
    labels = [
        p if len(setups) == 1 else (s if len(planners) == 1 else f"{s} {p}") for s, p in boxes
    ]
    width = 3.2 * len(deltas) + 0.25 * len(boxes) * len(deltas)
    fig, axes = plt.subplots(
        1, len(deltas), figsize=(width, 3.8), dpi=110, sharey=True, squeeze=False
    )
    for ax, delta in zip(axes[0], deltas, strict=True):
        data = [
            [
                scale * r[key]
                for r in rows
                if (r.get("setup", "main"), r["planner"]) == box
                and r["solved"]
                and r["delta"] in (delta, None)
            ]
            for box in boxes
        ]
        ax.boxplot([d or [np.nan] for d in data], showmeans=True)
        ax.set_xticks(range(1, len(boxes) + 1), labels, rotation=30, ha="right")
        ax.set_title("δ-free" if delta is None else f"δ = {delta:g}")
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    return _figure_bytes(fig)


def reliability_figure(per_setup: dict[str, dict[str, Any]]) -> bytes:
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


def min_distance_figure(groups: dict[tuple, list[dict[str, Any]]]) -> bytes:
    """Histograms of the executions' minimum signed distance, one per (setup, planner, delta)
    group of rows."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=110)
    for (setup, planner, delta), group in groups.items():
        values = np.concatenate([r["min_distances"] for r in group if "min_distances" in r])
        label = f"{planner}" + ("" if delta is None else f", δ = {delta:g}")
        label += f": {100 * np.mean(values < 0):.1f} % below 0"
        ax.hist(values, bins=40, alpha=0.5, label=label if setup == "main" else f"{setup} {label}")
    ax.axvline(0.0, color="k", lw=1)
    ax.set_xlabel("minimum signed distance of an execution (m)")
    ax.set_ylabel("executions")
    ax.legend(fontsize=8)
    return _figure_bytes(fig)
