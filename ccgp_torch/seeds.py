"""The one rule that derives every random choice of a run from its config's `seed`.

A sub-seed is `derive(seed, *key)`: the state of `numpy.random.SeedSequence(seed,
spawn_key=key)`, which is the same as the `key`-th child of `SeedSequence(seed).spawn(...)`,
so a sub-seed never depends on how many siblings were drawn, on the number of workers, or on
the backend. The keys:

    collect config seed s
        shard k                       derive(s, k)         its rollouts' torch.Generator
        scene j (scenes: N)           derive(s, j, 0)      the scene's collect seed (its
                                                           shards as above)
    train config seed s               torch.Generator(s)   hold-out split, inducing points,
                                                           SVGP minibatches and q(u) start
    experiment seed s
        start/goal pairs              numpy default_rng(s)
        pair i                        derive(s, i)         the seed of every plan of pair i
    plan seed p (a plan config's, or a sweep pair's)
        planning (OMPL)               ompl_seed(p)         reseeded before every plan
        execution trials              derive(p, 0)         torch.Generator of the trials
        LQG-MP candidate k            derive(p, 1, k)      its plan's seed p' (-> ompl_seed(p'))
        risk bound's tracker rollouts derive(p, 2) = b     torch.Generator (risk.expected_visits),
                                                           or the Monte Carlo estimate's first
                                                           look (numpy Generator; look l > 0:
                                                           derive(b, l))
        verification round v, look l  derive(p, 3, v, l)   torch.Generator of its executions
"""

from __future__ import annotations

import numpy as np

EXECUTION = 0  # key of the execution trials under a plan seed
LQG_MP = 1  # key of LQG-MP's candidates under a plan seed
BOUND = 2  # key of the risk bound's tracker rollouts
VERIFICATION = 3  # key of the verification executions
SCENE = 0  # second key of a scene's collect seed (the first is its index)


def derive(seed: int, *key: int) -> int:
    """A 63-bit seed for the sub-task `key` of a run seeded with `seed`."""
    state = np.random.SeedSequence(seed, spawn_key=key).generate_state(1, np.uint64)[0]
    return int(state >> 1)


def task_seeds(seed: int, count: int) -> list[int]:
    """`count` independent seeds, one per task: derive(seed, i) for i < count."""
    return [derive(seed, i) for i in range(count)]


def ompl_seed(seed: int) -> int:
    """The seed OMPL's generator gets for a plan seeded `seed` (OMPL refuses 0)."""
    return int(np.random.SeedSequence(seed).generate_state(1)[0]) or 1


def execution_seed(plan_seed: int) -> int:
    """The seed of a plan's execution trials."""
    return derive(plan_seed, EXECUTION)


def lqg_mp_seeds(plan_seed: int, candidates: int) -> list[int]:
    """The plan seeds of LQG-MP's candidate paths (distinct, so the candidates differ)."""
    return [derive(plan_seed, LQG_MP, k) for k in range(candidates)]


def bound_seed(plan_seed: int) -> int:
    """The seed of the tracker rollouts behind a plan's risk bound."""
    return derive(plan_seed, BOUND)


def verification_seed(plan_seed: int, round_: int, look: int) -> int:
    """The seed of a plan's verification executions in round `round_`, batch `look` (apart
    from its evaluation trials, so that a sweep's measurement never reuses what selected the
    path)."""
    return derive(plan_seed, VERIFICATION, round_, look)
