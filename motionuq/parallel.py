"""Serial and joblib runners: the only joblib (and dask) user but for `resident.py`,
which starts its one worker process with joblib's loky.

A runner maps a picklable function over items and returns the results in item order.
Work is always split and seeded before it is dispatched, so results never depend on the
number of workers or the backend.

Backends: `loky` (default; joblib worker processes), `threading`, `dask` (joblib's dask
backend over a dask.distributed Client: `scheduler` an address, or None to start a
LocalCluster), `serial`.

A worker process that dies (killed, out of memory, a crash in compiled code) breaks the
whole pool: the runner raises `BrokenRunError` (exit code 4) with one line naming what
happened; batches and sweeps add what is saved and that a rerun finishes the rest.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import re
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from motionuq.errors import EXIT_BROKEN_OFF, BrokenRunError

__all__ = ["BACKENDS", "EXIT_BROKEN_OFF", "BrokenRunError", "Runner"]

BACKENDS = ("loky", "threading", "dask", "serial")


def _is_worker_death(error: BaseException) -> bool:
    """Whether `error` is a pool's report of a lost worker (loky's TerminatedWorkerError;
    dask's KilledWorker, or a closed connection to the scheduler: the cluster went away).
    Other broken-pool errors (a task or result that cannot be unpickled) are not: a rerun
    would fail the same way, so they stay internal errors."""
    lost = (
        getattr(sys.modules.get("joblib.externals.loky.process_executor"),
                "TerminatedWorkerError", None),
        getattr(sys.modules.get("distributed"), "KilledWorker", None),
        getattr(sys.modules.get("distributed.comm.core"), "CommClosedError", None),
    )
    return any(kind is not None and isinstance(error, kind) for kind in lost)


def _describe_worker_death(error: BaseException) -> str:
    """One line for a lost worker, with its exit codes when the pool gives them."""
    codes = re.search(r"exit codes of the workers are \{([^}]*)\}", str(error))
    if codes:
        return f"a worker process died unexpectedly (exit code {codes.group(1)})"
    first = str(error).strip().splitlines()
    detail = f": {first[0]}" if first else ""
    return f"a worker process died unexpectedly ({type(error).__name__}{detail})"


@contextlib.contextmanager
def _worker_deaths() -> Iterator[None]:
    """Turn a pool's lost-worker exception into `BrokenRunError` (one line, no chain)."""
    try:
        yield
    except Exception as error:
        if not _is_worker_death(error):
            raise
        raise BrokenRunError(_describe_worker_death(error)) from None


class Runner:
    """Maps functions over items with `n_workers` workers of `backend`."""

    def __init__(
        self, n_workers: int = 1, backend: str = "loky", scheduler: str | None = None
    ) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
        if n_workers < 1:
            raise ValueError(f"workers must be >= 1, got {n_workers}")
        self.n_workers = n_workers
        self.backend = "serial" if n_workers == 1 and backend != "dask" else backend
        self.scheduler = scheduler
        self._client = None
        self._cluster = None

    def map(self, function: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        items = list(items)
        if self.backend == "serial" or (len(items) <= 1 and self.backend != "dask"):
            return [function(item) for item in items]
        import joblib

        with self._backend(), _worker_deaths():
            return joblib.Parallel(n_jobs=self.n_workers)(
                joblib.delayed(function)(item) for item in items
            )

    def imap(self, function: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        """Results as they come, in item order (for progress and incremental saving)."""
        items = list(items)
        if self.backend == "serial":
            for item in items:
                yield function(item)
            return
        import joblib

        with self._backend(), _worker_deaths():
            yield from joblib.Parallel(n_jobs=self.n_workers, return_as="generator")(
                joblib.delayed(function)(item) for item in items
            )

    def imap_unordered(
        self, function: Callable[[Any], Any], items: Iterable[Any]
    ) -> Iterator[tuple[int, Any]]:
        """(index, result) pairs as each item finishes, in any order: a finished result is
        handed over at once, even if an earlier item is still running. If a worker dies,
        every item finished by then is still handed over (also one that finished while the
        caller was busy with an earlier result), then `BrokenRunError` is raised.

        Futures, not joblib's unordered generator: that one stops handing over finished
        items once another has failed, so a result finished while the caller was saving
        the previous one would be lost.
        """
        items = list(items)
        if self.backend == "serial" or (len(items) <= 1 and self.backend != "dask"):
            for index, item in enumerate(items):
                yield index, function(item)
            return
        futures, completed, cancel = self._submit(function, items)
        order = {id(future): index for index, future in enumerate(futures)}
        handed: set[int] = set()
        try:
            with _worker_deaths():
                for future in completed:
                    error = future.exception()
                    if error is None:
                        handed.add(id(future))
                        yield order[id(future)], future.result()
                        continue
                    if not _is_worker_death(error):
                        raise error
                    # Hand over everything else that finished, then report the break.
                    for other in futures:
                        finished = other.done() and not other.cancelled()
                        if id(other) not in handed and finished and other.exception() is None:
                            handed.add(id(other))
                            yield order[id(other)], other.result()
                    raise BrokenRunError(_describe_worker_death(error)) from None
        finally:
            cancel()

    def _submit(
        self, function: Callable[[Any], Any], items: list[Any]
    ) -> tuple[list[Any], Iterator[Any], Callable[[], None]]:
        """Submit every item; return the futures, an iterator over them as they complete,
        and a function cancelling what has not started."""
        if self.backend == "dask":
            from dask.distributed import as_completed

            client = self._dask_client()
            futures = [client.submit(function, item, pure=False) for item in items]
            return futures, iter(as_completed(futures)), lambda: client.cancel(futures)
        if self.backend == "threading":
            executor = concurrent.futures.ThreadPoolExecutor(self.n_workers)
        else:
            from joblib.executor import get_memmapping_executor

            # joblib's own reusable loky executor (the one joblib.Parallel reuses too).
            executor = get_memmapping_executor(self.n_workers)
        futures = [executor.submit(function, item) for item in items]

        def cancel() -> None:
            for future in futures:
                future.cancel()
            if self.backend == "threading":
                executor.shutdown(wait=True)

        return futures, concurrent.futures.as_completed(futures), cancel

    @contextlib.contextmanager
    def _backend(self) -> Iterator[None]:
        import joblib

        if self.backend != "dask":
            with joblib.parallel_config(backend=self.backend, n_jobs=self.n_workers):
                yield
            return
        client = self._dask_client()
        with joblib.parallel_config(
            backend="dask", n_jobs=self.n_workers, wait_for_workers_timeout=60
        ):
            _ = client
            yield

    def _dask_client(self) -> Any:
        if self._client is not None:
            return self._client
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as error:  # pragma: no cover - depends on the extra
            raise RuntimeError(
                "the dask backend needs dask.distributed: pip install 'motionuq[dask]'"
            ) from error
        if self.scheduler:
            self._client = Client(self.scheduler)
        else:
            self._cluster = LocalCluster(
                n_workers=self.n_workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            self._client = Client(self._cluster)
        return self._client

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def __enter__(self) -> Runner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
