"""What plan.png shows: a car's tree along its curves, the legend clear of the map, failed
executions above the rest."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection

from ccgp_torch.config import WorldConfig
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.ompl import plan_path
from ccgp_torch.planning.validators import GeometricValidator
from ccgp_torch.viz.figures import plan_figure
from ccgp_torch.viz.plan_pictures import tree_polylines
from ccgp_torch.viz.rerun_log import GField
from ccgp_torch.worlds import World
from tests.helpers import TINY_WORLD, dubins_robot, linear_robot


def test_a_cars_tree_is_drawn_along_its_dubins_curves():
    robot = dubins_robot()
    vertices = np.array([[1.0, 1.0, 0.0], [2.0, 2.0, np.pi / 2], [1.0, 3.0, np.pi]])
    edges = np.array([[0, 1], [1, 2]])
    lines = tree_polylines(vertices, edges, robot)
    for line, (i, j) in zip(lines, edges, strict=True):
        np.testing.assert_allclose(line[0], vertices[i, :2], atol=1e-9)
        np.testing.assert_allclose(line[-1], vertices[j, :2], atol=1e-9)
        chord = np.linalg.norm(vertices[j, :2] - vertices[i, :2])
        assert np.linalg.norm(np.diff(line, axis=0), axis=1).sum() > 1.04 * chord  # it turns
    straight = tree_polylines(vertices[:, :2], edges, linear_robot())
    assert [len(line) for line in straight] == [2, 2]


def test_legend_is_below_the_map_and_failed_executions_on_top():
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    robot = linear_robot(motion_noise=0.5)  # noisy enough that some executions fail
    validator = GeometricValidator(world, robot)
    start, goal = np.array([0.5, 0.5]), np.array([5.5, 5.5])
    plan = plan_path(validator, world.bounds, start, goal, time_limit=5.0, seed=0)
    trials = execute_path(robot, world, plan.states, 30, seed=0)
    assert 0 < trials.success.sum() < 30
    xs = np.linspace(0, 6, 8)
    field = GField(xs, xs, np.ones((8, 8)))
    tree = tree_polylines(plan.tree_vertices, plan.tree_edges, robot)
    fig = plan_figure(world, field, 1.0, tree, plan.states, start, goal, "t", trials)
    ax = fig.axes[0]
    fig.canvas.draw()
    legend, frame = ax.get_legend().get_window_extent(), ax.get_window_extent()
    assert legend.y1 <= frame.y0  # below the map: it covers neither the goal nor the path
    path_z = max(line.get_zorder() for line in ax.lines if line.get_label() == "planned path")
    red = [c for c in ax.collections if isinstance(c, LineCollection) and c.get_zorder() == 4]
    assert red and all(c.get_zorder() > path_z for c in red)
