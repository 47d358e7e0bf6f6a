"""Where the cases run: a local process pool, or dask.distributed (the one module that
imports dask). Both behind :class:`Executor`: give it the cases, get the rows back as
they finish, in any order.
"""

from __future__ import annotations

import logging
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Protocol

from mmtrack.errors import IOFailure
from mmtrack.sweep.cases import Case
from mmtrack.sweep.worker import failed_row

Row = dict[str, Any]
LOCAL_WORKERS = {
    # forked from this process, mmtrack already imported (spawned workers import it again:
    # +0.6 s a case on a 20-case worker), and without the statistical profiler, which
    # samples the case's stack every 10 ms (8 % of a case; measured, benchmarks/RESULTS.md)
    "distributed.worker.multiprocessing-method": "fork",
    "distributed.worker.profile.enabled": False,
}
CaseFunction = Callable[[Case], Row]


class Executor(Protocol):
    """Runs cases; ``close`` ends it (``cancel``: drop the cases not started)."""

    workers: int

    def run(self, function: CaseFunction, cases: list[Case]) -> Iterator[Row]: ...

    def close(self, cancel: bool = False) -> None: ...


def _failed(case: Case, exc: BaseException) -> Row:
    """The row of a case whose worker failed outside the case (killed, lost)."""
    return failed_row(case, f"the worker failed: {type(exc).__name__}: {exc}")


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle


class ProcessPool:
    """``jobs`` local worker processes (``concurrent.futures``)."""

    def __init__(self, jobs: int) -> None:
        self.workers = jobs
        self._pool = ProcessPoolExecutor(max_workers=jobs, initializer=_ignore_sigint)

    def run(self, function: CaseFunction, cases: list[Case]) -> Iterator[Row]:
        futures = {self._pool.submit(function, case): case for case in cases}
        for future in as_completed(futures):
            try:
                yield future.result()
            except Exception as exc:  # a worker process died
                yield _failed(futures[future], exc)

    def close(self, cancel: bool = False) -> None:
        self._pool.shutdown(wait=not cancel, cancel_futures=cancel)


class DaskCluster:
    """A ``dask.distributed`` cluster: ``local`` starts a ``LocalCluster`` of ``jobs``
    single-threaded worker processes; an address (``tcp://host:8786``) joins a running one."""

    def __init__(self, address: str, jobs: int) -> None:
        import dask
        from dask.distributed import Client, LocalCluster

        self._cluster: Any = None
        try:
            if address == "local":
                with dask.config.set(LOCAL_WORKERS):
                    self._cluster = LocalCluster(
                        n_workers=jobs,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        silence_logs=logging.ERROR,
                    )
                self._client = Client(self._cluster)
            else:
                self._client = Client(address, timeout=10)
        except (OSError, TimeoutError, ValueError) as exc:
            self.close()
            raise IOFailure(f"cannot reach the Dask scheduler {address!r}: {exc}") from exc
        self.workers = max(1, len(self._client.scheduler_info().get("workers", {})))

    def run(self, function: CaseFunction, cases: list[Case]) -> Iterator[Row]:
        from dask.distributed import as_completed as dask_completed

        futures = self._client.map(function, cases, pure=False)
        owner = {future.key: case for future, case in zip(futures, cases)}
        for future in dask_completed(futures):
            try:
                yield future.result()
            except Exception as exc:  # the worker died or was lost
                yield _failed(owner[future.key], exc)

    def close(self, cancel: bool = False) -> None:
        client = getattr(self, "_client", None)
        if client is not None:
            client.close()
        if self._cluster is not None:
            self._cluster.close()


def executor(jobs: int, scheduler: str | None) -> Executor:
    """The process pool, or Dask when a ``scheduler`` (``local`` or an address) is given."""
    if scheduler:
        return DaskCluster(scheduler, jobs)
    return ProcessPool(jobs)
