"""Serial and joblib runners: the only joblib (and dask) user.

A runner maps a picklable function over items and returns the results in item order.
Work is always split and seeded before it is dispatched, so results never depend on the
number of workers or the backend.

Backends: `loky` (default; joblib worker processes), `threading`, `dask` (joblib's dask
backend over a dask.distributed Client: `scheduler` an address, or None to start a
LocalCluster), `serial`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Iterator
from typing import Any

BACKENDS = ("loky", "threading", "dask", "serial")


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

        with self._backend():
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

        with self._backend():
            yield from joblib.Parallel(n_jobs=self.n_workers, return_as="generator")(
                joblib.delayed(function)(item) for item in items
            )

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
