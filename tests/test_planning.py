"""Planning seeds and budgets: a plan depends on its own seed alone, whatever ran before it in
the process; an edge budget fixes it on any machine; threaded planners do not hang."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ccgp_torch.config import WorldConfig
from ccgp_torch.errors import PlanningError
from ccgp_torch.parallel import intra_op_threads
from ccgp_torch.planning.lqg_mp import plan_lqg_mp
from ccgp_torch.planning.ompl import plan_path
from ccgp_torch.planning.validators import GeometricValidator
from ccgp_torch.seeds import derive, lqg_mp_seeds, task_seeds
from ccgp_torch.worlds import World
from tests.helpers import TINY_WORLD, linear_robot


def _plan_result(seed: int, **options):
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    validator = GeometricValidator(world, linear_robot())
    start, goal = np.array([0.5, 0.5]), np.array([5.5, 5.5])
    return plan_path(validator, world.bounds, start, goal, seed=seed, **options)


def _plan(seed: int) -> np.ndarray:
    result = _plan_result(seed, time_limit=5.0)
    assert result.solved and not result.approximate
    return result.states


def test_an_edge_budget_stops_an_anytime_planner_at_the_same_plan():
    # RRT* refines until its budget ends: with a time budget, how far it gets depends on the
    # machine; with an edge budget (and ample time) it stops at the same tree every time.
    runs = [_plan_result(4, planner="RRTstar", time_limit=60.0, max_edges=400) for _ in range(2)]
    assert all(r.solved and 400 <= r.motion_checks < 420 for r in runs)
    assert runs[0].planning_time_s < 30  # it stopped at the edges, not the time
    assert np.array_equal(runs[0].states, runs[1].states)
    assert np.array_equal(runs[0].tree_vertices, runs[1].tree_vertices)


def test_threaded_planners_finish_and_refuse_an_edge_budget():
    # PRM checks its termination on a second thread; a Python condition there deadlocked.
    result = _plan_result(0, planner="PRM", time_limit=0.3, progress=True)
    assert result.planning_time_s < 5
    with pytest.raises(PlanningError, match="field 'edges'"):
        _plan_result(0, planner="PRM", time_limit=0.3, max_edges=10)


def test_intra_op_threads_are_set_inside_and_restored_after():
    from threadpoolctl import threadpool_info

    before = torch.get_num_threads()
    with intra_op_threads(1):
        assert torch.get_num_threads() == 1
        assert all(pool["num_threads"] == 1 for pool in threadpool_info())
    assert torch.get_num_threads() == before


def test_plans_in_one_process_follow_their_own_seeds():
    first, other, again = _plan(1), _plan(2), _plan(1)
    assert np.array_equal(first, again)  # seed 1 after seed 2 is seed 1 in a fresh process
    assert not np.array_equal(first, other)  # and a different seed plans a different tree
    assert np.array_equal(other, _plan(2))


def test_lqg_mp_candidates_get_distinct_seeds_and_differ():
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    seeds = lqg_mp_seeds(5, 4)
    assert len(set(seeds)) == 4 and derive(5, 0) not in seeds  # apart from the executions'
    result = plan_lqg_mp(
        world,
        linear_robot(),
        np.array([0.5, 0.5]),
        np.array([5.5, 5.5]),
        candidates=4,
        time_per_candidate=5.0,
        seed=5,
    )
    assert len(set(np.round(result.scores, 12))) > 1  # the candidates are different paths


def test_sub_seeds_do_not_depend_on_how_many_were_drawn():
    assert task_seeds(3, 2) == task_seeds(3, 10)[:2] == [derive(3, 0), derive(3, 1)]
