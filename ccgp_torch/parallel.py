"""Independent, seeded tasks on a local process pool (Ray support joins with the experiments).

Each task gets its own seed from `numpy.random.SeedSequence(seed).spawn`, so a result never
depends on how many workers ran it.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np
from tqdm.auto import tqdm


def task_seeds(seed: int, count: int) -> list[int]:
    """`count` independent 63-bit seeds derived from one seed."""
    return [
        int(s.generate_state(1, np.uint64)[0] >> 1)
        for s in np.random.SeedSequence(seed).spawn(count)
    ]


def map_tasks(
    fn: Callable[..., Any], tasks: Sequence[tuple], workers: int = 1, desc: str = ""
) -> list[Any]:
    """Run fn(*task) for every task, in order of `tasks` in the result, with a progress bar.

    workers == 1 runs in this process; more uses a spawn-started process pool (fork is unsafe
    with torch's and OMPL's threads).
    """
    bar = tqdm(
        total=len(tasks), desc=desc, unit="task", disable=None if tasks else True, leave=False
    )
    results: list[Any] = [None] * len(tasks)
    if workers <= 1 or len(tasks) <= 1:
        for i, task in enumerate(tasks):
            results[i] = fn(*task)
            bar.update()
    else:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(fn, *task): i for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                bar.update()
    bar.close()
    return results
