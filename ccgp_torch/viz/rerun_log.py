"""Logging a plan to rerun: the world, the g-field, the planner tree and the path.

Entity paths by meaning: `world/obstacles/*`, `world/bounds`, `gp/g_field` (an image, top row
= largest y), `plan/tree`, `plan/path` (segments coloured by g), `plan/start`, `plan/goal`.
The scene is static; the tree and path are logged on the `iteration` timeline at the
planner's final state. An arm's plan is logged in 3D instead (`log_arm_plan`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr
from scipy.spatial.transform import Rotation

from ccgp_torch.planning.execution import cut_at_collisions
from ccgp_torch.viz.colors import g_colors, g_norm
from ccgp_torch.worlds import Scene, World


@dataclass(frozen=True)
class GField:
    """g on a grid: values (H, W) with row i at ys[i], column j at xs[j]."""

    xs: np.ndarray
    ys: np.ndarray
    values: np.ndarray


def open_recording(
    application: str, save_path=None, spawn: bool = False, connect: str | None = None
):
    """A recording stream that saves to `save_path`, spawns a viewer, or connects to one."""
    rec = rr.RecordingStream(application)
    if spawn:
        rec.spawn()
    elif connect:
        rec.connect_grpc(connect)
    else:
        rec.save(str(save_path))
    return rec


def log_world(rec: rr.RecordingStream, world: World) -> None:
    (x0, x1), (y0, y1) = world.bounds
    rec.log(
        "world/bounds",
        rr.LineStrips2D([[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]], colors=[80, 80, 80]),
        static=True,
    )
    if len(world.box_centers):
        rec.log(
            "world/obstacles/boxes",
            rr.Boxes2D(
                centers=world.box_centers, half_sizes=world.box_half_sizes, colors=[60, 60, 60]
            ),
            static=True,
        )
    if len(world.circle_centers):
        rec.log(
            "world/obstacles/circles",
            rr.Points2D(world.circle_centers, radii=world.circle_radii, colors=[60, 60, 60]),
            static=True,
        )
    if len(world.edges):
        rec.log(
            "world/obstacles/meshes",
            rr.LineStrips2D(list(world.edges), colors=[60, 60, 60]),
            static=True,
        )


def log_plan(
    rec: rr.RecordingStream,
    world: World,
    field: GField,
    c: float,
    tree: list[np.ndarray],
    path: np.ndarray,
    path_g: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
) -> None:
    """Log one planning run. tree: the planner's edges as (P, 2) polylines; path: (K, 2)
    densified path points (a failed plan's closest path, or none), path_g: (K,) g there."""
    log_world(rec, world)
    norm = g_norm(field.values, c)
    rec.log("gp/g_field", rr.Image(g_colors(field.values, c, norm)[::-1].copy()), static=True)
    rec.log("plan/start", rr.Points2D([start], radii=0.12, colors=[30, 90, 230]), static=True)
    rec.log("plan/goal", rr.Points2D([goal], radii=0.12, colors=[230, 160, 20]), static=True)
    rec.set_time("iteration", sequence=len(tree))
    if tree:
        rec.log("plan/tree", rr.LineStrips2D(tree, colors=[150, 150, 200], radii=0.01))
    if len(path) >= 2:
        seg_g = np.minimum(path_g[:-1], path_g[1:])
        rec.log(
            "plan/path",
            rr.LineStrips2D(
                np.stack([path[:-1], path[1:]], axis=1),
                colors=g_colors(seg_g, c, norm),
                radii=0.04,
            ),
        )


def log_trials(
    rec: rr.RecordingStream,
    trajectories: np.ndarray,
    steps: np.ndarray,
    success: np.ndarray,
    first_collision: np.ndarray,
) -> None:
    """Executions: `eval/trials/<i>` trajectories (green: success, red: failure, up to where
    it first collided), `eval/collisions` those first collisions, and the robots' positions on
    the `step` timeline at `eval/robots`.

    Args:
        trajectories: (N, T + 1, 2) true states; steps: (N,) steps taken; success: (N,) bool;
        first_collision: (N,) the step each first collided in, -1 if none.
    """
    colors = np.where(success[:, None], [[40, 170, 60]], [[220, 40, 40]]).astype(np.uint8)
    tracks, hits = cut_at_collisions(trajectories, steps, first_collision)
    for i, track in enumerate(tracks):
        rec.log(
            f"eval/trials/{i}", rr.LineStrips2D([track], colors=colors[i], radii=0.01), static=True
        )
    if len(hits):
        rec.log("eval/collisions", rr.Points2D(hits, colors=[140, 0, 0], radii=0.06), static=True)
    for t in range(trajectories.shape[1]):
        rec.set_time("step", sequence=t)
        rec.log("eval/robots", rr.Points2D(trajectories[:, t], colors=colors, radii=0.05))


def log_scene(rec: rr.RecordingStream, scene: Scene) -> None:
    """Log a 3D scene's boxes, cylinders and spheres at `world/obstacles/*` (static)."""
    gray = [60, 60, 60]
    if len(scene.box_centers):
        rec.log(
            "world/obstacles/boxes",
            rr.Boxes3D(
                centers=scene.box_centers,
                half_sizes=scene.box_sizes / 2,
                quaternions=Rotation.from_matrix(scene.box_rotations).as_quat(),
                colors=gray,
            ),
            static=True,
        )
    if len(scene.cylinder_centers):
        rec.log(
            "world/obstacles/cylinders",
            rr.Cylinders3D(
                centers=scene.cylinder_centers,
                lengths=scene.cylinder_lengths,
                radii=scene.cylinder_radii,
                quaternions=Rotation.from_matrix(scene.cylinder_rotations).as_quat(),
                colors=gray,
            ),
            static=True,
        )
    if len(scene.sphere_centers):
        rec.log(
            "world/obstacles/spheres",
            rr.Ellipsoids3D(
                centers=scene.sphere_centers,
                half_sizes=np.repeat(scene.sphere_radii[:, None], 3, 1),
                colors=gray,
            ),
            static=True,
        )


def log_arm_plan(
    rec: rr.RecordingStream,
    scene: Scene,
    frames: np.ndarray,
    path_g: np.ndarray,
    c: float,
    tree: list[np.ndarray],
    ends: np.ndarray,
    trial_tips: list[np.ndarray] | None = None,
    trial_success: np.ndarray | None = None,
) -> None:
    """Log an arm's plan in 3D: `world/obstacles/*`, the planner's tree through the tips of its
    configurations at `plan/tree`, the arm at `plan/start` and `plan/goal`, the tip's path
    coloured by g at `plan/tip_path`, the arm itself at `plan/arm` on the `waypoint` timeline,
    and executed tip paths at `eval/trials/<i>` (green: success, red: failure).

    Args:
        frames: (K, F, 3) link-frame origins along the densified path; path_g: (K,) g there.
        tree: (P, 3) tip polylines; ends: (2, F, 3) the link frames at the start and the goal.
        trial_tips: per trial, (T, 3) tip positions; trial_success: (N,) bool.
    """
    log_scene(rec, scene)
    if tree:
        rec.log(
            "plan/tree", rr.LineStrips3D(tree, colors=[150, 150, 200], radii=0.003), static=True
        )
    for name, links, color in (
        ("start", ends[0], [30, 90, 230]),
        ("goal", ends[1], [230, 160, 20]),
    ):
        rec.log(f"plan/{name}", rr.LineStrips3D([links], colors=color, radii=0.02), static=True)
    norm = g_norm(path_g, c)
    tips = frames[:, -1]
    if len(tips) >= 2:
        seg_g = np.minimum(path_g[:-1], path_g[1:])
        rec.log(
            "plan/tip_path",
            rr.LineStrips3D(
                np.stack([tips[:-1], tips[1:]], 1), colors=g_colors(seg_g, c, norm), radii=0.01
            ),
            static=True,
        )
    colors = g_colors(path_g, c, norm)
    for k, links in enumerate(frames):
        rec.set_time("waypoint", sequence=k)
        rec.log("plan/arm", rr.LineStrips3D([links], colors=colors[k], radii=0.03))
    for i, tip in enumerate(trial_tips or []):
        color = [40, 170, 60] if trial_success is not None and trial_success[i] else [220, 40, 40]
        rec.log(f"eval/trials/{i}", rr.LineStrips3D([tip], colors=color, radii=0.004), static=True)
