"""Matplotlib figures a person looks at: the plan over the g-field, or an arm's plan."""

from __future__ import annotations

from typing import BinaryIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402
from matplotlib.patheffects import withStroke  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

from ccgp_torch.planning.execution import TrialResults, cut_at_collisions  # noqa: E402
from ccgp_torch.viz.colors import G_CMAP, g_norm  # noqa: E402
from ccgp_torch.viz.rerun_log import GField  # noqa: E402
from ccgp_torch.worlds import Scene, World  # noqa: E402


def _tree_lines(segments: list[np.ndarray]) -> LineCollection:
    """The planner's tree, thin and under everything else."""
    return LineCollection(segments, colors="steelblue", linewidths=0.4, alpha=0.6, zorder=1)


def _executions(
    ax, tracks: list[np.ndarray], success: np.ndarray, hits: np.ndarray, dims=(0, 1)
) -> list:
    """Executed trajectories (green: success, red: failed, cut at the first collision) with
    a cross where each first collided; the failures above the successes, so no success hides
    one. Returns legend handles."""
    handles = []
    for ok, color, alpha, lw, z in ((True, "green", 0.3, 0.6, 3), (False, "red", 0.8, 0.9, 4)):
        picked = [t[:, list(dims)] for t, s in zip(tracks, success, strict=True) if s == ok]
        if picked:
            ax.add_collection(LineCollection(picked, colors=color, alpha=alpha, lw=lw, zorder=z))
            word = "succeeded" if ok else "failed (collided or stopped short)"
            handles.append(Line2D([], [], color=color, lw=1.5, label=f"{len(picked)} {word}"))
    if len(hits):
        marks = ax.plot(hits[:, dims[0]], hits[:, dims[1]], "x", color="darkred", ms=6, mew=1.5)
        marks[0].set(zorder=5, label="first collision")
        handles.append(marks[0])
    return handles


def _legend_below(ax, handles: list) -> None:
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.12),
        ncol=min(3, len(handles)),
        fontsize=8,
        frameon=False,
    )


def save_png(fig: plt.Figure, out: BinaryIO) -> None:
    """Write `fig` to `out` as a PNG (the legend below the axes included) and close it."""
    fig.savefig(out, format="png", bbox_inches="tight")
    plt.close(fig)


def plan_figure(
    world: World,
    field: GField,
    c: float,
    tree: list[np.ndarray],
    path: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    title: str,
    trials: TrialResults | None = None,
    approximate: bool = False,
) -> plt.Figure:
    """The plan over the g-field (the contour g = c in black), obstacles, the planner's
    tree (polylines), the path (dashed: an approximate path that ends short of the goal), the
    executed trajectories, start and goal, with the legend below the map."""
    fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=110)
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
        ax.add_collection(LineCollection(list(world.edges), colors="0.25", linewidths=1.2))
    handles = []
    if tree:
        ax.add_collection(_tree_lines(tree))
        handles.append(Line2D([], [], color="steelblue", lw=1, label="planner tree"))
    if len(path):
        style = "--" if approximate else "-"
        label = "closest path (not solved)" if approximate else "planned path"
        line = ax.plot(*path.T, style, color="navy", lw=1.6, zorder=6, label=label)[0]
        line.set_path_effects([withStroke(linewidth=3.5, foreground="white")])  # over the runs
        handles.append(line)
    if trials is not None:
        tracks, hits = cut_at_collisions(trials.trajectories, trials.steps, trials.first_collision)
        handles += _executions(ax, tracks, trials.success, hits)
    handles.append(ax.plot(*start, "o", color="blue", ms=8, zorder=7, label="start")[0])
    handles.append(ax.plot(*goal, "*", color="orange", mec="k", ms=14, zorder=7, label="goal")[0])
    _legend_below(ax, handles)
    fig.colorbar(image, ax=ax, label="g(x) = E[d] / sqrt(2 V[d])  (black: g = c)", shrink=0.8)
    ax.set(
        xlim=(x0, x1), ylim=(y0, y1), aspect="equal", title=title, xlabel="x (m)", ylabel="y (m)"
    )
    return fig


def _arm_poses(ax, frames: np.ndarray, ends: np.ndarray | None, dims: tuple[int, int]) -> list:
    """The arm at a few configurations along the path (light to dark blue), and at its start
    and goal; returns legend handles."""
    a, b = dims
    handles = []
    poses = np.linspace(0, len(frames) - 1, min(6, len(frames))).round().astype(int)
    for shade, k in zip(np.linspace(0.3, 0.8, len(poses)), poses, strict=True):
        ax.plot(frames[k, :, a], frames[k, :, b], "-o", color=plt.cm.Blues(shade), lw=2, ms=2)
    if len(poses):
        handles.append(Line2D([], [], color=plt.cm.Blues(0.55), lw=2, label="arm along path"))
    if ends is not None:
        for links, color, name in ((ends[0], "tab:cyan", "start"), (ends[1], "navy", "goal")):
            ax.plot(links[:, a], links[:, b], "-o", color=color, lw=3, ms=3, zorder=5)
            handles.append(Line2D([], [], color=color, lw=3, label=f"arm at {name}"))
    return handles


def _legend_under_views(fig: plt.Figure, axes: np.ndarray, handles: list) -> None:
    """One legend for every view, below them; two views stand apart enough for the side
    view's axis label."""
    if len(axes) == 1:
        _legend_below(axes[0], handles)
        return
    fig.subplots_adjust(wspace=0.3)
    fig.canvas.draw()  # the axes' final boxes (equal aspect)
    bottom = min(ax.get_position().y0 for ax in axes) - 0.06
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.45, bottom), ncol=4,
               fontsize=8, frameon=False)  # fmt: skip


def arm_plan_figure(
    scene: Scene,
    frames: np.ndarray,
    path_g: np.ndarray,
    c: float,
    title: str,
    tree: list[np.ndarray] | None = None,
    ends: np.ndarray | None = None,
    trial_tips: np.ndarray | None = None,
    trials: TrialResults | None = None,
) -> plt.Figure:
    """An arm's plan from above (x-y) and, for an arm that leaves the
    plane, from the side (x-z): the obstacles, the arm at its start and goal and at a few
    configurations along the path (light to dark blue), the tip's path coloured by g, the
    planner's tree through the tips of its configurations, and the executed tip paths, with a
    legend.

    Args:
        frames: (K, F, 3) link-frame origins along the densified path; path_g: (K,) g there.
        tree: (P, 3) tip polylines; ends: (2, F, 3) the link frames at the start and the goal.
        trial_tips: (N, T + 1, 3) the tip along each of the `trials`' executions.
    """
    shown = np.concatenate([f for f in (frames, ends) if f is not None and len(f)])
    planar = np.ptp(shown[..., 2]) < 1e-6
    views = [((0, 1), "y")] if planar else [((0, 1), "y"), ((0, 2), "z")]
    fig, axes = plt.subplots(1, len(views), figsize=(6.4 * len(views), 6.4), dpi=110)
    axes = np.atleast_1d(axes)
    norm = g_norm(path_g, c)
    hulls = scene.hull_points()  # boxes and cylinders: drawn as their projections' hulls
    extent = np.concatenate(
        [
            *(np.abs(h) for h in hulls),
            np.abs(scene.sphere_centers) + scene.sphere_radii[:, None],
            [[np.abs(shown).max()] * 3],
        ]
    ).max(0)
    runs = None
    if trial_tips is not None and trials is not None:
        runs = cut_at_collisions(trial_tips, trials.steps, trials.first_collision)
    segments = None
    for ax, ((a, b), label) in zip(axes, views, strict=True):
        handles = []  # the same in every view
        for points in hulls:
            flat = points[:, [a, b]]
            ax.add_patch(Polygon(flat[ConvexHull(flat).vertices], color="0.3", alpha=0.7))
        for center, radius in zip(scene.sphere_centers, scene.sphere_radii, strict=True):
            ax.add_patch(Circle(center[[a, b]], radius, color="0.3", alpha=0.7))
        if tree:
            ax.add_collection(_tree_lines([t[:, [a, b]] for t in tree]))
            handles.append(Line2D([], [], color="steelblue", lw=1, label="tree (tip positions)"))
        handles += _arm_poses(ax, frames, ends, (a, b))
        if len(frames) >= 2:
            tips = frames[:, -1][:, [a, b]]
            pairs = list(np.stack([tips[:-1], tips[1:]], 1))
            segments = LineCollection(pairs, cmap=G_CMAP, norm=norm, linewidths=2.0, zorder=6)
            segments.set_path_effects([withStroke(linewidth=3.5, foreground="white")])
            segments.set_array(np.minimum(path_g[:-1], path_g[1:]))
            ax.add_collection(segments)
            handles.append(Line2D([], [], color="goldenrod", lw=2, label="tip path (colour: g)"))
        if runs is not None and trials is not None:
            handles += _executions(ax, runs[0], trials.success, runs[1], (a, b))
        pad = 0.1 * extent.max()
        ax.set(
            aspect="equal",
            xlim=(-extent[a] - pad, extent[a] + pad),
            ylim=(-extent[b] - pad, extent[b] + pad),
            xlabel="x (m)",
            ylabel=f"{label} (m)",
        )
    _legend_under_views(fig, axes, handles)
    if segments is not None:
        bar = fig.colorbar(segments, ax=axes, label="g along the tip's path (black: c)", shrink=0.8)
        bar.ax.axhline(c, color="k")
    fig.suptitle(title)
    return fig
