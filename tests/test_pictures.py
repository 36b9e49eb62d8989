"""What plan.png shows: a car's tree along its curves, the legend clear of the map, the path
above the executions, failed executions cut where they first collided, and a title that says
what was planned."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from matplotlib.collections import LineCollection

from ccgp_torch.config import SceneConfig, WorldConfig
from ccgp_torch.planning.execution import cut_at_collisions, execute_path
from ccgp_torch.planning.ompl import plan_path
from ccgp_torch.planning.validators import GeometricValidator
from ccgp_torch.viz.figures import arm_plan_figure, plan_figure
from ccgp_torch.viz.plan_pictures import plan_title, tree_polylines
from ccgp_torch.viz.rerun_log import GField
from ccgp_torch.worlds import Scene, World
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
    path_z = min(line.get_zorder() for line in ax.lines if line.get_label() == "planned path")
    runs = [c for c in ax.collections if isinstance(c, LineCollection) and c.get_zorder() > 1]
    red = [c for c in runs if c.get_zorder() == 4]
    assert red and all(c.get_zorder() > 3 for c in red)  # failures above the successes
    assert all(c.get_zorder() < path_z for c in runs)  # the path above every execution
    crosses = [line for line in ax.lines if line.get_label() == "first collision"]
    collided = trials.first_collision >= 0
    assert len(crosses) == 1 and len(crosses[0].get_xdata()) == collided.sum()


def test_executions_are_drawn_up_to_where_they_first_collided():
    rng = np.random.default_rng(0)
    tracks = rng.normal(size=(5, 9, 2))
    steps = np.array([8, 3, 8, 6, 2])
    first = np.array([-1, 1, 4, -1, 0])
    cut, hits = cut_at_collisions(tracks, steps, first)
    for track, drawn, n, k in zip(tracks, cut, steps, first, strict=True):
        end = n if k < 0 else k + 1  # step k moves from point k to point k + 1
        np.testing.assert_array_equal(drawn, track[: end + 1])
    np.testing.assert_array_equal(hits, tracks[[1, 2, 4], [2, 5, 1]])


def test_a_budgeted_plans_title_shows_budget_bound_and_a_short_delta():
    outcome = SimpleNamespace(
        config=SimpleNamespace(
            planner="RRT", validator=SimpleNamespace(kind="certified"), risk=0.05,
            delta=0.012344200954977251, trials=100, budget="10 s",
        ),
        result=SimpleNamespace(solved=True, approximate=False),
        trials=SimpleNamespace(success_rate=0.96),
        bound=SimpleNamespace(bound=0.0261),
    )  # fmt: skip
    assert plan_title(outcome) == (
        "RRT + CCGP (certified), path budget 5 %, model bound 2.61 % (per-state delta 0.0123)"
        "\n96 % of 100 executions succeeded"
    )
    outcome.config.risk = None
    assert plan_title(outcome).startswith("RRT + CCGP (certified), delta = 0.0123\n")


def test_an_arm_leaving_the_plane_gets_one_legend_under_both_views():
    scene = Scene.from_config(
        SceneConfig.model_validate(
            {"kind": "scene", "obstacles": [{"type": "box", "center": [0.5, 0, 0.2],
                                             "size": [0.2, 0.2, 0.4]}]}
        )
    )  # fmt: skip
    t = np.linspace(0, 1, 20)[:, None]
    tip = np.stack([0.3 + 0.2 * t[:, 0], 0.2 * t[:, 0], 0.4 - 0.3 * t[:, 0]], -1)
    frames = np.stack([np.zeros_like(tip), tip / 2, tip], 1)  # (K, 3 frames, 3)
    fig = arm_plan_figure(scene, frames, np.linspace(1, 3, 20), 1.5, "t", ends=frames[[0, -1]])
    top, side = fig.axes[:2]
    assert top.get_legend() is None and side.get_legend() is None and len(fig.legends) == 1
    fig.canvas.draw()
    legend = fig.legends[0].get_window_extent()
    assert legend.y1 <= min(top.get_window_extent().y0, side.get_window_extent().y0)
    label = side.yaxis.label.get_window_extent()
    assert label.x0 > top.get_window_extent().x1  # the side view's z label clear of the top view
