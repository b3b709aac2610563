"""The executor seam: results in order, the same from every executor, one BLAS thread per
worker without touching this process's environment."""

from __future__ import annotations

import os

import pytest

from oatrace.core import Executor
from oatrace.sim.parallel import ProcessExecutor, SerialExecutor, executor_for


def _square(x: int) -> int:
    return x * x


def _blas_threads(_: int) -> list[int]:
    from threadpoolctl import threadpool_info

    return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]


def test_executors_conform_and_keep_the_order():
    for ex in (SerialExecutor(), ProcessExecutor(2), executor_for(1), executor_for(2)):
        assert isinstance(ex, Executor)
        assert list(ex.map(_square, [3, 1, 2])) == [9, 1, 4]
    assert executor_for(1).workers == 1 and executor_for(2).workers == 2
    with pytest.raises(ValueError, match="workers >= 1"):
        ProcessExecutor(0)


def test_process_workers_use_one_blas_thread_and_leave_the_environment(monkeypatch):
    pytest.importorskip("threadpoolctl")
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    threads = list(ProcessExecutor(2).map(_blas_threads, [0, 1]))
    assert all(t and set(t) == {1} for t in threads), threads
    assert "OPENBLAS_NUM_THREADS" not in os.environ
