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
    fn: Callable[..., Any],
    tasks: Sequence[tuple],
    workers: int = 1,
    desc: str = "",
    fresh_process: bool = False,
) -> list[Any]:
    """Run fn(*task) for every task, in order of `tasks` in the result, with a progress bar.

    workers == 1 runs in this process; more uses a spawn-started process pool (fork is unsafe
    with torch's and OMPL's threads). `fresh_process` runs every task in a new process, for
    libraries with process-wide random state (OMPL seeds its samplers once per process), so
    that a task's result does not depend on which tasks ran before it in the same worker.
    """
    bar = tqdm(
        total=len(tasks), desc=desc, unit="task", disable=None if tasks else True, leave=False
    )
    results: list[Any] = [None] * len(tasks)
    if not fresh_process and (workers <= 1 or len(tasks) <= 1):
        for i, task in enumerate(tasks):
            results[i] = fn(*task)
            bar.update()
    elif tasks:
        ctx = multiprocessing.get_context("spawn")
        per_child = 1 if fresh_process else None
        with ProcessPoolExecutor(
            max_workers=max(1, workers), mp_context=ctx, max_tasks_per_child=per_child
        ) as pool:
            futures = {pool.submit(fn, *task): i for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                bar.update()
    bar.close()
    return results
