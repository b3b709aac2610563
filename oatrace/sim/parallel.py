"""Executors: how independent offline jobs run (the `oatrace.core.Executor` seam).

`SerialExecutor` runs them one after the other in this process; `ProcessExecutor(workers)`
in a pool of spawned worker processes, each limited to one BLAS thread (set in the worker's
initializer, never in this process's environment), so k jobs use k cores and give the same
numbers as the serial path. `DaskExecutor(client)` runs them as tasks of a Dask cluster
(the optional ``distributed`` extra, imported only by whoever builds the client).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class SerialExecutor:
    """Every job in this process, in order."""

    @property
    def workers(self) -> int:
        return 1

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        for x in items:
            yield fn(x)


def _one_blas_thread() -> None:
    """Worker initializer: one BLAS/OpenMP thread in this worker (threadpoolctl when it is
    installed, which limits the already loaded libraries; else the environment of the
    worker alone, read by the libraries it loads afterwards)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = "1"
    else:
        threadpool_limits(limits=1)


@dataclass(frozen=True)
class ProcessExecutor:
    """A pool of ``workers`` spawned processes per `map` call (at most one per job).

    Results come back in the order of ``items``; a job's exception is raised in the
    caller. One job (or ``workers == 1``) runs in this process, without a pool.
    """

    n_workers: int

    def __post_init__(self) -> None:
        if self.n_workers < 1:
            raise ValueError(f"ProcessExecutor needs workers >= 1, got {self.n_workers}")

    @property
    def workers(self) -> int:
        return self.n_workers

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        jobs = list(items)
        if self.n_workers == 1 or len(jobs) <= 1:
            yield from SerialExecutor().map(fn, jobs)
            return
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(
            max_workers=min(self.n_workers, len(jobs)),
            mp_context=mp.get_context("spawn"),
            initializer=_one_blas_thread,
        ) as ex:
            yield from ex.map(fn, jobs)


@dataclass(frozen=True)
class DaskExecutor:
    """The jobs as tasks of a ``distributed.Client`` (one per job, results in order).

    A job's exception is raised in the caller; ``workers``: the cluster's worker count now.
    """

    client: Any

    @property
    def workers(self) -> int:
        return max(1, len(self.client.scheduler_info()["workers"]))

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        futures = self.client.map(fn, list(items), pure=False)
        for f in futures:
            yield f.result()


def executor_for(workers: int) -> SerialExecutor | ProcessExecutor:
    """`SerialExecutor` for ``workers == 1``, else a `ProcessExecutor` of that size."""
    return SerialExecutor() if workers <= 1 else ProcessExecutor(workers)


__all__ = ["DaskExecutor", "ProcessExecutor", "SerialExecutor", "executor_for"]
