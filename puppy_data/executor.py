"""Where the embarrassingly parallel work runs: local processes, or a Dask cluster.

Both backends hand out a :class:`concurrent.futures.Executor`, so the callers
(the collector's runs, the studies' cross-validation) are written once:

``local`` (default)
    a :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers``
    processes started with ``spawn`` (each builds its own MuJoCo model from
    the data files; nothing but picklable specs and results crosses over).
``dask``
    Dask's ``distributed``: a ``Client`` of the scheduler at ``address``
    (``tcp://host:8786``, see ``docs/cluster.md``), or without an address a
    ``LocalCluster`` of ``workers`` single-threaded worker processes on this
    machine; its ``client.get_executor()`` is the executor. Only picklable
    arguments go to the workers, which import this package themselves.

scikit-learn's cross-validation parallelises through joblib; :func:`joblib_backend`
gives the joblib backend name to use with the same choice.

Results never depend on the backend or the number of workers: every unit of
work is seeded by its own description (a run's spec, a fold's index).
"""

from __future__ import annotations

import contextlib
from concurrent.futures import Executor, ProcessPoolExecutor
from multiprocessing import get_context
from typing import Iterator

from .errors import PuppyError

BACKENDS = ("local", "dask")


class ExecutorError(PuppyError):
    """The chosen backend cannot be used (not installed, scheduler unreachable)."""


def _dask_client(address: str | None, workers: int):
    try:
        from distributed import Client, LocalCluster
    except ImportError as err:
        raise ExecutorError(None, "the dask backend needs Dask's distributed package: "
                                  "pip install 'puppy-smc[dask]'") from err
    if address is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        return Client(cluster), cluster
    try:
        return Client(address, timeout="10s"), None
    except (OSError, TimeoutError) as err:
        raise ExecutorError(None, f"cannot reach the Dask scheduler at {address}: {err}") from err


@contextlib.contextmanager
def executor(backend: str = "local", *, workers: int = 1, address: str | None = None,
             initializer=None, initargs: tuple = ()) -> Iterator[Executor]:
    """An executor of the chosen backend, shut down on leaving the ``with`` block.

    Parameters
    ----------
    backend : {"local", "dask"}
    workers : int
        Local processes, or the workers of a local Dask cluster (ignored with ``address``).
    address : str, optional
        A running Dask scheduler (``tcp://host:8786``).
    initializer, initargs
        Local processes only: called once in each worker as ``initializer(*initargs)``
        (the way to hand a worker a ``multiprocessing`` queue).
    """
    if backend not in BACKENDS:
        raise ExecutorError(None, f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    if workers < 1:
        raise ExecutorError(None, f"workers must be at least 1, got {workers}")
    if address is not None and backend != "dask":
        raise ExecutorError(None, "--address names a Dask scheduler: use it with --backend dask")
    if initializer is not None and backend != "local":
        raise ExecutorError(None, "a worker initializer is only supported by the local backend")
    if backend == "local":
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                                 initializer=initializer, initargs=initargs) as pool:
            try:
                yield pool
            except BaseException:
                pool.shutdown(cancel_futures=True)  # a failure or Ctrl-C: start no more work
                raise
        return
    client, cluster = _dask_client(address, workers)
    try:
        with client.get_executor(pure=False) as pool:
            yield pool
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def joblib_backend(backend: str = "local", *, workers: int = 1, address: str | None = None) -> Iterator[int]:
    """Set joblib (and so scikit-learn's ``n_jobs``) to the chosen backend; yields the n_jobs to pass."""
    import joblib

    if backend not in BACKENDS:
        raise ExecutorError(None, f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    if backend == "local":
        with joblib.parallel_config(backend="loky", n_jobs=workers):
            yield workers
        return
    client, cluster = _dask_client(address, workers)
    try:
        with joblib.parallel_config(backend="dask"):
            yield -1
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


__all__ = ["BACKENDS", "ExecutorError", "executor", "joblib_backend"]
