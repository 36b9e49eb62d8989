"""Independent, seeded tasks on a local process pool (the default) or on Ray (for a cluster).

Each task gets its own seed (ccgp_torch.seeds), so a result never depends on how many workers,
or which backend, ran it.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from typing import Any, Literal

import torch
from threadpoolctl import ThreadpoolController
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


_pools: dict[int, ThreadpoolController] = {}


def _thread_pools() -> ThreadpoolController:
    """The process's BLAS and OpenMP pools, found again only after a module was imported
    (one may have loaded another BLAS, as scipy does): threadpoolctl's search reads
    /proc/self/maps, about 2 ms a call, which every plan paid inside its timer."""
    key = len(sys.modules)
    if key not in _pools:
        _pools.clear()
        _pools[key] = ThreadpoolController()
    return _pools[key]


@contextmanager
def intra_op_threads(count: int | None) -> Iterator[None]:
    """Run the block with `count` torch and BLAS threads (None: leave them as they are).

    The planner's hot loop works on tiny matrices (a few points against n training states),
    where extra threads gain little and, on a machine another process keeps busy, spin-wait
    for cores they do not get: measured in benchmarks/shared_machine.py.
    """
    if count is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        with _thread_pools().limit(limits=count):
            yield
    finally:
        torch.set_num_threads(before)


def map_tasks(
    fn: Callable[..., Any],
    tasks: Sequence[tuple],
    workers: int = 1,
    desc: str = "",
    isolated: bool = False,
    backend: Backend = "pool",
    address: str | None = None,
) -> list[Any]:
    """Run fn(*task) for every task, in order of `tasks` in the result, with a progress bar.

    backend "pool": workers == 1 runs in this process; more uses a spawn-started process pool
    (fork is unsafe with torch's and OMPL's threads). backend "ray": tasks run as Ray tasks on
    the cluster at `address` (None starts a local Ray instance with `workers` CPUs).
    A task's result must depend on its arguments alone, not on which tasks ran before it in
    the same worker (planning reseeds OMPL for every plan, so it does). `isolated` runs the
    tasks in worker processes even for one worker: BLAS sums in another order with more
    threads, so a sweep's floats (g, predicted probabilities) would differ in their last bits
    between one worker in this process and a pool of one-thread workers.
    """
    bar = tqdm(
        total=len(tasks), desc=desc, unit="task", disable=None if tasks else True, leave=False
    )
    if not tasks:
        results: list[Any] = []
    elif backend == "ray":
        results = _map_ray(fn, tasks, workers, address, bar)
    elif not isolated and (workers <= 1 or len(tasks) <= 1):
        results = []
        for task in tasks:
            results.append(fn(*task))
            bar.update()
    else:
        results = [None] * len(tasks)
        ctx = multiprocessing.get_context("spawn")
        with (
            _one_thread_per_worker(),
            ProcessPoolExecutor(max_workers=max(1, workers), mp_context=ctx) as pool,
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
    address: str | None,
    bar: tqdm,
) -> list[Any]:
    """The Ray backend: one Ray task per task, one CPU each."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray: Ray is not installed; pip install -e '.[ray]'") from None
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(
            address=address,
            num_cpus=max(1, workers) if address is None else None,  # a cluster has its own
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    try:
        remote = ray.remote(num_cpus=1)(fn)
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
