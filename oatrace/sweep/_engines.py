"""Where a sweep's runs (and a check's recordings) execute: serial, a process pool, Dask.

An engine runs ``fn(shared, job)`` for every job and yields a `TaskResult` per job as it
completes (any order). ``shared`` (the prepared design) is shipped once per worker, never
once per job: the process pool sends it to each worker when the worker starts (a
per-process cache); Dask scatters it to every worker (``broadcast=True``) and passes its
future to every task. A job whose worker dies (killed, ``os._exit``, out of memory) loses
only itself: it is run again on a new worker up to ``retries`` times, then reported with
the reason; the other jobs go on. ``fn``'s own exceptions are its result (the sweep records
them), or, raised, a failed `TaskResult`.

Dask is optional (the ``distributed`` extra): `dask_available` says whether it is
installed; ``engine="dask"`` without it is one clear error line.
"""

from __future__ import annotations

import importlib.util
import os
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from oatrace.core import Executor, OatraceError
from oatrace.sim.parallel import DaskExecutor, ProcessExecutor, SerialExecutor

ENGINES = ("serial", "process", "dask")


@dataclass(frozen=True)
class TaskResult:
    """Job ``index`` finished: its ``value``, or ``error`` (one line) and no value;
    ``attempts``: how many workers it took (> 1 after a worker died under it)."""

    index: int
    value: Any = None
    error: str | None = None
    attempts: int = 1


def dask_available() -> bool:
    """Whether ``dask.distributed`` is installed (the ``distributed`` extra)."""
    return importlib.util.find_spec("distributed") is not None


def _one_line(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}".splitlines()[0]


@dataclass
class SerialEngine:
    """Every job in this process, one after the other (a job cannot kill a worker here)."""

    workers: int = 1

    @property
    def executor(self) -> Executor:
        return SerialExecutor()

    def map_unordered(self, fn: Callable[[Any, Any], Any], shared: Any, jobs: Sequence[Any],
                      retries: int = 1) -> Iterator[TaskResult]:
        del retries
        for i, job in enumerate(jobs):
            try:
                yield TaskResult(i, fn(shared, job))
            except Exception as e:
                yield TaskResult(i, error=_one_line(e))

    def close(self) -> None:
        pass


def _worker_main(conn: Any) -> None:
    """A process-pool worker: the shared object once, then jobs until None."""
    from oatrace.sim.parallel import _one_blas_thread

    _one_blas_thread()
    shared = conn.recv()
    while True:
        msg = conn.recv()
        if msg is None:
            return
        i, fn, job = msg
        try:
            out: tuple[Any, ...] = (i, fn(shared, job), None)
        except Exception as e:
            out = (i, None, _one_line(e) + "\n" + traceback.format_exc(limit=3))
        conn.send(out)


@dataclass
class ProcessEngine:
    """``workers`` spawned processes, each given the shared object once when it starts and
    then one job at a time, so the parent knows which job a dead worker was running."""

    workers: int

    @property
    def executor(self) -> Executor:
        return ProcessExecutor(self.workers) if self.workers > 1 else SerialExecutor()

    def map_unordered(self, fn: Callable[[Any, Any], Any], shared: Any, jobs: Sequence[Any],
                      retries: int = 1) -> Iterator[TaskResult]:
        import multiprocessing as mp
        from multiprocessing.connection import wait

        ctx = mp.get_context("spawn")
        todo = list(range(len(jobs)))[::-1]
        attempts = [0] * len(jobs)
        busy: dict[Any, tuple[Any, Any, int | None]] = {}  # conn -> (process, conn, job)

        def start() -> None:
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker_main, args=(child,), daemon=True)
            p.start()
            child.close()
            parent.send(shared)
            busy[parent] = (p, parent, None)

        def feed(conn: Any) -> None:
            p, _, _ = busy[conn]
            if todo:
                i = todo.pop()
                attempts[i] += 1
                busy[conn] = (p, conn, i)
                conn.send((i, fn, jobs[i]))
            else:
                conn.send(None)
                p.join()
                del busy[conn]

        try:
            for _ in range(min(self.workers, len(jobs))):
                start()
            for conn in list(busy):
                feed(conn)
            while busy:
                sentinels = {busy[c][0].sentinel: c for c in busy}
                ready = wait([*busy, *sentinels])
                for r in ready:
                    conn = sentinels.get(r, r)
                    if conn not in busy:
                        continue
                    p, _, i = busy[conn]
                    try:
                        if r is conn or conn.poll():
                            idx, value, error = conn.recv()
                            yield TaskResult(idx, value, error.splitlines()[0] if error else None,
                                             attempts[idx])
                            feed(conn)
                            continue
                    except (EOFError, OSError):
                        pass
                    p.join()  # the worker died under job i
                    del busy[conn]
                    conn.close()
                    if i is not None:
                        if attempts[i] <= retries:
                            todo.append(i)
                        else:
                            yield TaskResult(i, error=f"worker process died (exit code "
                                             f"{p.exitcode}) during this run, "
                                             f"{attempts[i]} attempt(s)", attempts=attempts[i])
                    if todo and len(busy) < self.workers:
                        start()
                        feed(next(reversed(busy)))
        finally:
            for p, conn, _ in list(busy.values()):
                p.kill()
                p.join()
                conn.close()

    def close(self) -> None:
        pass


@dataclass
class DaskEngine:
    """A Dask ``Client``: of ``scheduler`` (``tcp://host:port``, a running cluster) or of an
    embedded `LocalCluster` of ``workers`` processes, one thread each, on loopback.

    retries: how many times a job is rescheduled after its worker died; for the embedded
    cluster it is the scheduler's ``allowed-failures`` (a remote scheduler keeps its own).
    """

    workers: int
    scheduler: str | None = None
    retries: int = 1
    client: Any = field(default=None, init=False)
    cluster: Any = field(default=None, init=False)

    def __post_init__(self) -> None:
        if not dask_available():
            raise OatraceError("--engine dask needs the 'distributed' extra: pip install "
                               "'oatrace[distributed]' (missing: dask[distributed])")
        import dask
        from distributed import Client, LocalCluster

        with dask.config.set({"distributed.scheduler.allowed-failures": self.retries,
                              "logging.distributed": "error"}):
            if self.scheduler is None:
                self.cluster = LocalCluster(
                    n_workers=self.workers, threads_per_worker=1, processes=True,
                    host="127.0.0.1", dashboard_address=":0", silence_logs=40,
                )
                self.client = Client(self.cluster)
            else:
                try:
                    self.client = Client(self.scheduler, timeout=10)
                except (OSError, TimeoutError) as e:
                    raise OatraceError(f"cannot reach the Dask scheduler {self.scheduler}: "
                                       f"{_one_line(e)}") from None
                self.workers = max(1, len(self.client.scheduler_info()["workers"]))

    @property
    def executor(self) -> Executor:
        return DaskExecutor(self.client)

    def map_unordered(self, fn: Callable[[Any, Any], Any], shared: Any, jobs: Sequence[Any],
                      retries: int = 1) -> Iterator[TaskResult]:
        from distributed import as_completed

        del retries  # the scheduler's allowed-failures (set when the cluster was made)
        if not jobs:
            return
        shared_f = self.client.scatter(shared, broadcast=True, hash=False)
        futs = {self.client.submit(fn, shared_f, job, pure=False): i
                for i, job in enumerate(jobs)}
        for f in as_completed(futs):
            i = futs[f]
            try:
                yield TaskResult(i, f.result())
            except Exception as e:
                yield TaskResult(i, error=_dask_error(e), attempts=self.retries + 1)
            f.release()

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _dask_error(e: BaseException) -> str:
    if type(e).__name__ == "KilledWorker":
        return f"worker died during this run ({_one_line(e)})"
    return _one_line(e)


Engine = SerialEngine | ProcessEngine | DaskEngine


def make_engine(kind: str | None, *, workers: int | None = None, scheduler: str | None = None,
                retries: int = 1) -> Engine:
    """The engine of ``--engine`` (None: dask with ``--scheduler``, else process for more
    than one worker, else serial); workers default to the CPUs of this machine."""
    if kind is None:
        kind = "dask" if scheduler else ("process" if (workers or 1) > 1 else "serial")
    if kind not in ENGINES:
        raise OatraceError(f"--engine {kind!r} unknown; known: {', '.join(ENGINES)}")
    if scheduler and kind != "dask":
        raise OatraceError("--scheduler needs --engine dask")
    n = workers or os.cpu_count() or 1
    if kind == "serial":
        return SerialEngine()
    if kind == "process":
        return ProcessEngine(n)
    return DaskEngine(n, scheduler, retries)


__all__ = ["ENGINES", "DaskEngine", "Engine", "ProcessEngine", "SerialEngine", "TaskResult",
           "dask_available", "make_engine"]
