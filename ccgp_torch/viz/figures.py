"""Matplotlib figures a person looks at: the plan over the g-field, or an arm's plan."""

from __future__ import annotations

from typing import BinaryIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from ccgp_torch.execution import TrialResults  # noqa: E402
from ccgp_torch.viz.colors import G_CMAP, g_norm  # noqa: E402
from ccgp_torch.viz.rerun_log import GField  # noqa: E402
from ccgp_torch.worlds import Scene, World  # noqa: E402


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
            ax.plot(*track[: steps + 1, :2].T, color="green" if ok else "red", lw=0.5, alpha=0.35)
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


def plot_arm_plan(
    out: BinaryIO,
    scene: Scene,
    frames: np.ndarray,
    path_g: np.ndarray,
    c: float,
    title: str,
    trial_tips: list[np.ndarray] | None = None,
    trial_success: np.ndarray | None = None,
) -> None:
    """Write a PNG to `out`: an arm's plan from above (x-y) and, for an arm that leaves the
    plane, from the side (x-z): the obstacles, the arm at a few configurations along the path
    (light to dark), the tip's path coloured by g, and the executed tip paths (green: success,
    red: failure).

    Args:
        frames: (K, F, 3) link-frame origins along the densified path; path_g: (K,) g there.
    """
    planar = np.ptp(frames[..., 2]) < 1e-6 if len(frames) else True
    views = [((0, 1), "y")] if planar else [((0, 1), "y"), ((0, 2), "z")]
    fig, axes = plt.subplots(1, len(views), figsize=(6.4 * len(views), 5.6), dpi=110)
    axes = np.atleast_1d(axes)
    norm = g_norm(path_g, c)
    reach = np.abs(frames).max() if len(frames) else 1.0
    extent = np.concatenate(
        [
            scene.box_centers + scene.box_sizes / 2,
            -(scene.box_centers - scene.box_sizes / 2),
            np.abs(scene.sphere_centers) + scene.sphere_radii[:, None],
            [[reach] * 3],
        ]
    ).max(0)
    for ax, ((a, b), label) in zip(axes, views, strict=True):
        for center, size in zip(scene.box_centers, scene.box_sizes, strict=True):
            corner = center[[a, b]] - size[[a, b]] / 2
            ax.add_patch(Rectangle(corner, *size[[a, b]], color="0.3", alpha=0.7))
        for center, radius in zip(scene.sphere_centers, scene.sphere_radii, strict=True):
            ax.add_patch(Circle(center[[a, b]], radius, color="0.3", alpha=0.7))
        for i, tip in enumerate(trial_tips or []):
            color = "green" if trial_success[i] else "red"
            ax.plot(tip[:, a], tip[:, b], color=color, lw=0.5, alpha=0.35)
        poses = np.linspace(0, len(frames) - 1, min(8, len(frames))).round().astype(int)
        for shade, k in zip(np.linspace(0.25, 1.0, len(poses)), poses, strict=True):
            ax.plot(frames[k, :, a], frames[k, :, b], "-o", color=plt.cm.Blues(shade), lw=3, ms=3)
        tips = frames[:, -1][:, [a, b]]
        segments = LineCollection(np.stack([tips[:-1], tips[1:]], 1), cmap=G_CMAP, norm=norm)
        segments.set_array(np.minimum(path_g[:-1], path_g[1:]))
        segments.set_linewidth(2.0)
        ax.add_collection(segments)
        pad = 0.1 * extent.max()
        ax.set(
            aspect="equal",
            xlim=(-extent[a] - pad, extent[a] + pad),
            ylim=(-extent[b] - pad, extent[b] + pad),
            xlabel="x (m)",
            ylabel=f"{label} (m)",
        )
    bar = fig.colorbar(segments, ax=axes, label="g along the tip's path (black: c)")
    bar.ax.axhline(c, color="k")
    fig.suptitle(title)
    fig.savefig(out, format="png")
    plt.close(fig)
