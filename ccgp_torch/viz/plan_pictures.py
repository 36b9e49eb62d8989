"""plan.rrd and plan.png of a planned and executed path (the pictures `ccgp plan` writes)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ccgp_torch.files import atomic_write_bytes
from ccgp_torch.planning.validators import EdgeValidator
from ccgp_torch.planning.workflow import PlanOutcome
from ccgp_torch.robots import Robot
from ccgp_torch.robots.arm import ArmRobot, scene_of
from ccgp_torch.robots.dubins import dubins_curve
from ccgp_torch.robots.planar import plane
from ccgp_torch.viz.figures import arm_plan_figure, plan_figure, save_png
from ccgp_torch.viz.rerun_log import (
    GField,
    log_arm_plan,
    log_plan,
    log_trials,
    open_recording,
)
from ccgp_torch.worlds import Scene, World

FIELD_HEADINGS = 8  # a car's g-field picture shows the worst of this many headings
TREE_SPACING = 0.1  # metres between the drawn points of a car's tree edges


def g_field(validator: EdgeValidator, bounds: np.ndarray, resolution: int, state_dim: int = 2):
    """g on a resolution x resolution grid over the bounds (for pictures); for (x, y, theta)
    states the minimum over FIELD_HEADINGS headings."""
    xs = np.linspace(bounds[0, 0], bounds[0, 1], resolution)
    ys = np.linspace(bounds[1, 0], bounds[1, 1], resolution)
    grid = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)  # (H W, 2), row-major in y
    if state_dim == 2:
        g = validator.g(grid)
    else:
        headings = np.linspace(-np.pi, np.pi, FIELD_HEADINGS, endpoint=False)
        g = np.min(
            [validator.g(np.column_stack([grid, np.full(len(grid), h)])) for h in headings], 0
        )
    return GField(xs, ys, g.reshape(resolution, resolution))


def tree_polylines(vertices: np.ndarray, edges: np.ndarray, robot: Robot) -> list[np.ndarray]:
    """The planner's tree as polylines in the picture's space: in the plane for planar robots
    (a car's edges along their Dubins curves, as it planned them), and for an arm through the
    tip positions of the tree's configurations (straight between them)."""
    if not len(edges):
        return []
    if isinstance(robot, ArmRobot):
        return list(robot.joint_positions(vertices)[:, -1][edges])  # (E, 2, 3)
    if robot.turning_radius is not None:
        rho = robot.turning_radius
        return [dubins_curve(vertices[i], vertices[j], rho, TREE_SPACING)[:, :2] for i, j in edges]
    return list(vertices[edges][..., :2])


def plan_title(outcome: PlanOutcome) -> str:
    """The picture's title: planner and validator, the per-state delta or the path budget with
    the model's bound, how the executions went, and a failed plan said so."""
    config, result, trials, bound = outcome.config, outcome.result, outcome.trials, outcome.bound
    title = f"{config.planner} + CCGP ({config.validator.kind}), "
    if config.risk is None:
        title += f"delta = {config.delta:.3g}"
    else:
        title += f"path budget {100 * config.risk:g} %"
        title += f", model bound {100 * bound.bound:.2f} %" if bound is not None else ""
        title += f" (per-state delta {config.delta:.3g})"
    if trials:
        title += f"\n{100 * trials.success_rate:.0f} % of {config.trials} executions succeeded"
    if not result.solved:
        shown = "the tree and the closest path (dashed)" if result.approximate else "the tree"
        title += f"\nno solution within {config.budget}: {shown}"
    return title


def write_plan_pictures(
    outcome: PlanOutcome,
    world: World | Scene,
    robot: Robot,
    out: Path,
    spawn: bool = False,
    connect: str | None = None,
) -> None:
    """Write out/plan.rrd (or stream it to a viewer) and out/plan.png: the world, the tree, the
    path (dashed when it is an approximate one), start and goal, and the executions; a failed
    plan says so in the title."""
    result = outcome.result
    title = plan_title(outcome)
    tree = tree_polylines(result.tree_vertices, result.tree_edges, robot)
    rec = open_recording("ccgp_plan", out / "plan.rrd", spawn=spawn, connect=connect)
    png = io.BytesIO()
    if isinstance(robot, ArmRobot):
        fig = _arm_pictures(rec, outcome, scene_of(world), robot, tree, title)
    else:
        fig = _planar_pictures(rec, outcome, plane(world), robot.state_dim, tree, title)
    save_png(fig, png)
    rec.flush()
    atomic_write_bytes(out / "plan.png", png.getvalue())


def _arm_pictures(
    rec, outcome: PlanOutcome, scene: Scene, robot: ArmRobot, tree: list[np.ndarray], title: str
) -> Figure:
    """Log an arm's plan to the recording; its figure (the arm drawn along the path)."""
    config, trials = outcome.config, outcome.trials
    start, goal = np.asarray(config.start), np.asarray(config.goal)
    dense, dense_g, c = outcome.reference, outcome.reference_g, outcome.threshold_c
    ends = robot.joint_positions(np.stack([start, goal]))  # (2, F, 3)
    frames = robot.joint_positions(dense) if len(dense) else np.zeros((0, *ends.shape[1:]))
    tip_tracks = tips = success = None
    if trials:  # one batched FK of every trial, then each cut at its last step
        tip_tracks = robot.joint_positions(trials.trajectories)[..., -1, :]  # (N, T + 1, 3)
        tips = [t[: n + 1] for t, n in zip(tip_tracks, trials.steps, strict=True)]
        success = trials.success
    log_arm_plan(rec, scene, frames, dense_g, c, tree, ends, tips, success)
    return arm_plan_figure(scene, frames, dense_g, c, title, tree, ends, tip_tracks, trials)


def _planar_pictures(
    rec, outcome: PlanOutcome, world: World, state_dim: int, tree: list[np.ndarray], title: str
) -> Figure:
    """Log a planar robot's plan (its g field, tree, path, executions); its figure."""
    config, result, trials = outcome.config, outcome.result, outcome.trials
    start, goal = np.asarray(config.start)[:2], np.asarray(config.goal)[:2]
    dense, dense_g, c = outcome.reference, outcome.reference_g, outcome.threshold_c
    field = g_field(outcome.reporter, world.bounds, config.field_resolution, state_dim)
    path = dense[:, :2]  # pictures are in the plane (a car's heading dropped)
    log_plan(rec, world, field, c, tree, path, dense_g, start, goal)
    if trials:
        positions = trials.trajectories[..., :2]
        log_trials(rec, positions, trials.steps, trials.success, trials.first_collision)
    return plan_figure(world, field, c, tree, path, start, goal, title, trials, result.approximate)
