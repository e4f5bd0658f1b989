"""Monte Carlo executors: where the runs of a suite execute.

``make_executor`` picks one from ``--workers`` and ``--executor``: ``_InProcess`` (one batch after
another in the driver), ``_LocalPool`` (a spawn-context process pool that survives a dead
worker) or ``_DaskPool`` (an existing Dask scheduler). The unit of work is a batch of runs
(:func:`~harness.suite.runs.execute_batch`, one run for ``--batch 1``); each executor yields the
runs' records as their batches finish, in any order; only the driver writes files.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
from collections.abc import Iterator, Sequence

from harness.suite.config import SuiteError
from harness.suite.runs import RunTask, drawn_disturbance, error_record, execute_batch

__all__ = [
    "check_executor",
    "make_executor",
    "worker_count",
]


def _default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def worker_count(requested: int | None, runs: int) -> tuple[int, str | None]:
    """Local processes for ``runs`` runs: ``requested`` (default: every core), at most the
    cores and the runs; and a note when ``requested`` was lowered (more processes than cores
    only cost memory and start-up).
    """
    cores = _default_workers()
    if requested is not None and requested < 1:
        raise SuiteError(f"--workers must be at least 1; got {requested}")
    count = max(1, min(cores if requested is None else requested, cores, runs))
    if requested is None or count == requested:
        return count, None
    reason = f"{cores} core{'s' if cores != 1 else ''} available"
    if runs < min(requested, cores):
        reason = f"{runs} run{'s' if runs != 1 else ''} to do"
    return count, f"--workers {requested} lowered to {count} ({reason})"


def check_executor(executor: str) -> None:
    """Refuse an ``--executor`` that is neither ``local`` nor a Dask address."""
    if executor != "local" and not executor.startswith(
        ("dask://", "tcp://", "tls://", "inproc://")
    ):
        raise SuiteError(f"--executor must be 'local' or 'dask://HOST:PORT'; got {executor!r}")


def _ignore_interrupts() -> None:
    """Worker initialiser: Ctrl-C is the driver's to handle (it stops the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _InProcess:
    """``--workers 1``: runs in the driver, one after another (no process start-up)."""

    def map_unordered(self, batches: Sequence[Sequence[RunTask]]) -> Iterator[dict[str, object]]:
        for batch in batches:
            yield from execute_batch(batch)

    def close(self) -> None:
        pass


class _LocalPool:
    """``--workers K``: a spawn-context process pool (MuJoCo and FCL are not fork-safe and
    FCL holds the GIL, so processes, started fresh). A dead worker breaks the pool: it is
    restarted and the unfinished runs resubmitted; a run in flight during two breaks is
    recorded as an error.
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.pool = self._start()
        self.busy = False  # runs in flight (an interrupted suite)

    def _start(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_ignore_interrupts,
        )

    def map_unordered(self, batches: Sequence[Sequence[RunTask]]) -> Iterator[dict[str, object]]:
        queue = [list(batch) for batch in reversed(batches)]
        breaks: dict[int, int] = {}
        in_flight: dict[cf.Future, list[RunTask]] = {}
        limit = 4 * self.workers
        self.busy = True
        while queue or in_flight:
            while queue and len(in_flight) < limit:
                batch = queue.pop()
                in_flight[self.pool.submit(execute_batch, batch)] = batch
            done, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
            broken: list[RunTask] = []
            for future in done:
                batch = in_flight.pop(future)
                try:
                    yield from future.result()
                except cf.process.BrokenProcessPool:
                    broken += batch
            if broken:
                for batch in in_flight.values():
                    broken += batch
                in_flight.clear()
                self.pool.shutdown(wait=False, cancel_futures=True)
                self.pool = self._start()
                # the runs of a broken batch go again one by one, to find the run that breaks
                for task in broken:
                    breaks[task.run] = breaks.get(task.run, 0) + 1
                    if breaks[task.run] >= 2:
                        yield error_record(
                            task,
                            "WorkerDied: the worker process died twice while running this "
                            "run (out of memory, a crash in native code, or killed)",
                            "WorkerDied",
                            drawn_disturbance(task.disturbance, task.seed, task.coupling),
                        )
                    else:
                        queue.append([task])
        self.busy = False

    def close(self) -> None:
        # a finished suite waits for its idle workers to exit: a pool left to the interpreter's
        # exit hook can print "Exception ignored ... Bad file descriptor" (CPython 3.11) when
        # several suites ran in one process; an interrupted one does not wait for its runs
        self.pool.shutdown(wait=not self.busy, cancel_futures=True)


class _DaskPool:
    """``--executor dask://HOST:PORT``: runs on an existing Dask distributed scheduler; results
    come back to the driver, which alone writes the files.
    """

    def __init__(self, address: str, *, timeout: float = 3.0) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise SuiteError(
                "--executor dask:// needs dask and distributed (pip install 'mtepp[cluster]')"
            ) from None
        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise SuiteError(
                f"--executor: cannot reach the Dask scheduler at {address} within {timeout:g} s "
                f"({type(exc).__name__}); start one (dask scheduler) or check HOST:PORT"
            ) from None
        self.limit = max(4, 4 * sum(self.client.nthreads().values()))

    def map_unordered(self, batches: Sequence[Sequence[RunTask]]) -> Iterator[dict[str, object]]:
        from distributed import as_completed

        queue = [list(batch) for batch in reversed(batches)]
        by_key: dict[str, list[RunTask]] = {}

        def submit() -> object:
            batch = queue.pop()
            future = self.client.submit(execute_batch, batch, pure=False)
            by_key[future.key] = batch
            return future

        pending = as_completed(
            [submit() for _ in range(min(self.limit, len(queue)))], loop=self.client.loop
        )
        for future in pending:
            batch = by_key.pop(future.key)
            try:
                yield from future.result()
            except Exception as exc:
                for task in batch:
                    yield error_record(
                        task,
                        f"{type(exc).__name__}: {exc}",
                        type(exc).__name__,
                        drawn_disturbance(task.disturbance, task.seed, task.coupling),
                    )
            if queue:
                pending.add(submit())

    def close(self) -> None:
        self.client.close()


def make_executor(executor: str, workers: int) -> _InProcess | _LocalPool | _DaskPool:
    """The executor: ``workers`` local processes (1: in this process) or a Dask cluster."""
    check_executor(executor)
    if executor == "local":
        if workers < 1:
            raise SuiteError(f"--workers must be at least 1; got {workers}")
        return _InProcess() if workers == 1 else _LocalPool(workers)
    if executor.startswith("dask://"):
        return _DaskPool("tcp://" + executor.removeprefix("dask://"))
    return _DaskPool(executor)
