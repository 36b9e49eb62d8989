"""Independent, seeded tasks on a local process pool (the default) or on Ray (for a cluster).

Each task gets its own seed from `numpy.random.SeedSequence(seed).spawn`, so a result never
depends on how many workers, or which backend, ran it.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from typing import Any, Literal

import numpy as np
from tqdm.auto import tqdm

from ccgp_torch.errors import ConfigError

Backend = Literal["pool", "ray"]
# One thread per worker process, as Ray gives a task with num_cpus=1: no oversubscription, and
# the same BLAS reduction order (hence bit-identical numbers) on both backends.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _one_thread_per_worker() -> Iterator[None]:
    """Workers started inside this block use one BLAS/OpenMP thread unless the user chose."""
    unset = [name for name in THREAD_VARIABLES if name not in os.environ]
    os.environ.update({name: "1" for name in unset})
    try:
        yield
    finally:
        for name in unset:
            os.environ.pop(name, None)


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
    backend: Backend = "pool",
    address: str | None = None,
) -> list[Any]:
    """Run fn(*task) for every task, in order of `tasks` in the result, with a progress bar.

    backend "pool": workers == 1 runs in this process; more uses a spawn-started process pool
    (fork is unsafe with torch's and OMPL's threads). backend "ray": tasks run as Ray tasks on
    the cluster at `address` (None starts a local Ray instance with `workers` CPUs).
    `fresh_process` runs every task in a new process, for libraries with process-wide random
    state (OMPL seeds its samplers once per process), so that a task's result does not depend
    on which tasks ran before it in the same worker.
    """
    bar = tqdm(
        total=len(tasks), desc=desc, unit="task", disable=None if tasks else True, leave=False
    )
    if not tasks:
        results: list[Any] = []
    elif backend == "ray":
        results = _map_ray(fn, tasks, workers, fresh_process, address, bar)
    elif not fresh_process and (workers <= 1 or len(tasks) <= 1):
        results = []
        for task in tasks:
            results.append(fn(*task))
            bar.update()
    else:
        results = [None] * len(tasks)
        ctx = multiprocessing.get_context("spawn")
        per_child = 1 if fresh_process else None
        with (
            _one_thread_per_worker(),
            ProcessPoolExecutor(
                max_workers=max(1, workers), mp_context=ctx, max_tasks_per_child=per_child
            ) as pool,
        ):
            futures = {pool.submit(fn, *task): i for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                bar.update()
    bar.close()
    return results


def _map_ray(
    fn: Callable[..., Any],
    tasks: Sequence[tuple],
    workers: int,
    fresh_process: bool,
    address: str | None,
    bar: tqdm,
) -> list[Any]:
    """The Ray backend: one Ray task per task; `max_calls=1` gives each a fresh worker process."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray: Ray is not installed; pip install -e '.[ray]'") from None
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    started_here = not ray.is_initialized()
    if started_here:
        local = {"num_cpus": max(1, workers)} if address is None else {}
        ray.init(
            address=address,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
            **local,
        )
    try:
        remote = ray.remote(max_calls=1 if fresh_process else 0, num_cpus=1)(fn)
        pending = {remote.remote(*task): i for i, task in enumerate(tasks)}
        results: list[Any] = [None] * len(tasks)
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                results[pending.pop(ref)] = ray.get(ref)
                bar.update()
        return results
    finally:
        if started_here:
            ray.shutdown()
