"""Planning seeds: a plan depends on its own seed alone, whatever ran before it in the process."""

from __future__ import annotations

import numpy as np

from ccgp_torch.config import WorldConfig
from ccgp_torch.lqg_mp import plan_lqg_mp
from ccgp_torch.planning import plan_path
from ccgp_torch.seeds import derive, lqg_mp_seeds, task_seeds
from ccgp_torch.validators import GeometricValidator
from ccgp_torch.worlds import World
from tests.helpers import TINY_WORLD, linear_robot


def _plan(seed: int, planner: str = "RRT") -> np.ndarray:
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    validator = GeometricValidator(world, linear_robot())
    start, goal = np.array([0.5, 0.5]), np.array([5.5, 5.5])
    result = plan_path(validator, world.bounds, start, goal, time_limit=5.0, seed=seed)
    assert result.exact
    return result.states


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
