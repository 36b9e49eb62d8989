"""Matplotlib figures a person looks at: the plan over the g-field."""

from __future__ import annotations

from typing import BinaryIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from ccgp_torch.evaluate import TrialResults  # noqa: E402
from ccgp_torch.viz.colors import G_CMAP, g_norm  # noqa: E402
from ccgp_torch.viz.rerun_log import GField  # noqa: E402
from ccgp_torch.worlds import World  # noqa: E402


def plot_plan(
    out: BinaryIO,
    world: World,
    field: GField,
    c: float,
    tree_vertices: np.ndarray,
    tree_edges: np.ndarray,
    path: np.ndarray,
    title: str,
    trials: TrialResults | None = None,
) -> None:
    """Write a PNG to `out`: g-field (the contour g = c in black), obstacles, tree, path and
    the executed trajectories (green: success, red: failure)."""
    fig, ax = plt.subplots(figsize=(6.4, 5.6), dpi=110)
    (x0, x1), (y0, y1) = world.bounds
    image = ax.imshow(
        field.values,
        origin="lower",
        extent=(x0, x1, y0, y1),
        cmap=G_CMAP,
        norm=g_norm(field.values, c),
        alpha=0.75,
    )
    ax.contour(field.xs, field.ys, field.values, levels=[c], colors="k", linewidths=1.0)
    for center, half in zip(world.box_centers, world.box_half_sizes, strict=True):
        ax.add_patch(Rectangle(center - half, *(2 * half), color="0.25"))
    for center, radius in zip(world.circle_centers, world.circle_radii, strict=True):
        ax.add_patch(Circle(center, radius, color="0.25"))
    if len(world.edges):  # mesh cross-sections: their outlines
        ax.add_collection(LineCollection(world.edges, colors="0.25", linewidths=1.2))
    for i, j in tree_edges:
        ax.plot(*tree_vertices[[i, j]].T, color="steelblue", lw=0.4, alpha=0.6)
    if trials is not None:
        for track, steps, ok in zip(trials.trajectories, trials.steps, trials.success, strict=True):
            ax.plot(*track[: steps + 1].T, color="green" if ok else "red", lw=0.5, alpha=0.35)
    if len(path):
        ax.plot(*path.T, color="navy", lw=2.0, marker="o", ms=3)
        ax.plot(*path[0], "o", color="blue", ms=8, label="start")
        ax.plot(*path[-1], "*", color="orange", ms=12, label="goal")
        ax.legend(loc="upper right", fontsize=8)
    fig.colorbar(image, ax=ax, label="g(x) = E[d] / sqrt(2 V[d])  (black: g = c)")
    ax.set(
        xlim=(x0, x1), ylim=(y0, y1), aspect="equal", title=title, xlabel="x (m)", ylabel="y (m)"
    )
    fig.tight_layout()
    fig.savefig(out, format="png")
    plt.close(fig)
