"""plan.rrd and plan.png of a planned and executed path (the pictures `ccgp plan` writes)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ccgp_torch.files import atomic_write_bytes
from ccgp_torch.plan_execute import PlanOutcome
from ccgp_torch.robots import Robot
from ccgp_torch.validators import DenseValidator, EdgeValidator
from ccgp_torch.viz.figures import plot_arm_plan, plot_plan
from ccgp_torch.viz.rerun_log import (
    GField,
    log_arm_plan,
    log_plan,
    log_trials,
    open_recording,
)
from ccgp_torch.worlds import Scene, World

FIELD_HEADINGS = 8  # a car's g-field picture shows the worst of this many headings


def g_field(validator: EdgeValidator, bounds: np.ndarray, resolution: int, state_dim: int = 2):
    """g on a resolution x resolution grid over the bounds (for pictures); for (x, y, theta)
    states the minimum over FIELD_HEADINGS headings."""
    xs = np.linspace(*bounds[0], resolution)
    ys = np.linspace(*bounds[1], resolution)
    grid = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)  # (H W, 2), row-major in y
    if state_dim == 2:
        g = validator.g(grid)
    else:
        headings = np.linspace(-np.pi, np.pi, FIELD_HEADINGS, endpoint=False)
        g = np.min(
            [validator.g(np.column_stack([grid, np.full(len(grid), h)])) for h in headings], 0
        )
    return GField(xs, ys, g.reshape(resolution, resolution))


def write_plan_pictures(
    outcome: PlanOutcome,
    reporter: DenseValidator,
    world: World | Scene,
    robot: Robot,
    out: Path,
    spawn: bool = False,
    connect: str | None = None,
) -> None:
    """Write out/plan.rrd (or stream it to a viewer) and out/plan.png; `reporter` gives the
    g-field of planar worlds."""
    config, result, trials = outcome.config, outcome.result, outcome.trials
    title = f"{config.planner} + CCGP ({config.validator.kind}), delta = {config.delta}"
    if trials:
        title += f"\n{100 * trials.success_rate:.0f} % of {config.trials} executions succeeded"
    rec = open_recording("ccgp_plan", out / "plan.rrd", spawn=spawn, connect=connect)
    png = io.BytesIO()
    dense, dense_g, c = outcome.reference, outcome.reference_g, outcome.threshold_c
    if isinstance(world, Scene):
        _arm_pictures(rec, png, world, robot, dense, dense_g, c, title, trials)
    else:
        field = g_field(reporter, world.bounds, config.field_resolution, robot.state_dim)
        # Pictures are in the plane (a car's heading dropped).
        tree = (result.tree_vertices[:, :2], result.tree_edges)
        start, goal = np.asarray(config.start)[:2], np.asarray(config.goal)[:2]
        log_plan(rec, world, field, c, *tree, dense[:, :2], dense_g, start, goal)
        if trials:
            log_trials(rec, trials.trajectories[..., :2], trials.steps, trials.success)
        plot_plan(png, world, field, c, *tree, dense[:, :2], title, trials)
    rec.flush()
    atomic_write_bytes(out / "plan.png", png.getvalue())


def _arm_pictures(rec, png, scene: Scene, robot: Robot, dense, dense_g, c, title, trials) -> None:
    """An arm's plan.rrd (3D) and plan.png (top and side views) of the densified path."""
    frames = robot.joint_positions(dense) if len(dense) else np.zeros((0, 1, 3))
    tips = success = None
    if trials:  # one batched FK of every trial, then each cut at its last step
        tip_tracks = robot.joint_positions(trials.trajectories)[..., -1, :]  # (N, T + 1, 3)
        tips = [t[: n + 1] for t, n in zip(tip_tracks, trials.steps, strict=True)]
        success = trials.success
    log_arm_plan(rec, scene, frames, dense_g, c, tips, success)
    plot_arm_plan(png, scene, frames, dense_g, c, title, tips, success)
