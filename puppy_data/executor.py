"""Where the embarrassingly parallel work runs: local processes, or a Dask cluster.

A backend is an object of one protocol, :class:`Backend`, chosen once from the
command line's ``--backend``, ``--jobs`` and ``--address`` by
:func:`backend_from`; the callers (the collector's runs, the studies'
cross-validation) then ask it for a :class:`concurrent.futures.Executor`
(:meth:`Backend.executor`) or for joblib's setting (:meth:`Backend.joblib`),
and are written once:

:class:`LocalProcesses` (``local``, the default)
    a :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers``
    processes started with ``spawn`` (each builds its own MuJoCo model from
    the data files; nothing but picklable specs and results crosses over).
:class:`DaskCluster` (``dask``)
    Dask's ``distributed``: a ``Client`` of the scheduler at ``address``
    (``tcp://host:8786``, see ``docs/cluster.md``), or without an address a
    ``LocalCluster`` of ``workers`` single-threaded worker processes on this
    machine; its ``client.get_executor()`` is the executor. Only picklable
    arguments go to the workers, which import this package themselves.

Results never depend on the backend or the number of workers: every unit of
work is seeded by its own description (a run's spec, a fold's index).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import AbstractContextManager
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, ClassVar, Protocol

from .errors import PuppyError


#: How long a Dask client tries to reach a given scheduler before giving up.
CONNECT_TIMEOUT = "10s"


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
        return Client(address, timeout=CONNECT_TIMEOUT), None
    except (OSError, TimeoutError) as err:
        raise ExecutorError(None, f"cannot reach the Dask scheduler at {address}: {err}") from err


class Backend(Protocol):
    """Where parallel work runs; :func:`backend_from` builds one from the command line's choices."""

    #: The name ``--backend`` takes.
    name: ClassVar[str]
    #: Whether :meth:`executor` can start each worker with an initializer (workers on this machine, started
    #: by the executor itself: the way to hand them a ``multiprocessing`` queue).
    supports_initializer: ClassVar[bool]
    #: Local processes, or the workers of a local Dask cluster.
    workers: int

    def executor(self, initializer: Callable[..., None] | None = None,
                 initargs: tuple = ()) -> AbstractContextManager[Executor]:
        """An executor, shut down on leaving the ``with`` block; ``initializer(*initargs)`` runs once in
        each worker (only where :attr:`supports_initializer`)."""

    def joblib(self) -> AbstractContextManager[int]:
        """Set joblib (and so scikit-learn's ``n_jobs``) to this backend; yields the n_jobs to pass."""

    def runs_inline(self, n_tasks: int) -> bool:
        """Whether ``n_tasks`` units of work are better run in this process, with no worker started."""

    @classmethod
    def from_options(cls, workers: int, address: str | None) -> Backend:
        """The backend of ``--jobs`` and ``--address``; :class:`ExecutorError` for an address it cannot use."""


@dataclass(frozen=True)
class LocalProcesses:
    """``workers`` processes on this machine, started with ``spawn``."""

    workers: int = 1
    name: ClassVar[str] = "local"
    supports_initializer: ClassVar[bool] = True

    @classmethod
    def from_options(cls, workers: int, address: str | None) -> LocalProcesses:
        if address is not None:
            raise ExecutorError(None, "--address names a Dask scheduler: use it with --backend dask")
        return cls(workers)

    @contextlib.contextmanager
    def executor(self, initializer: Callable[..., None] | None = None, initargs: tuple = ()) -> Iterator[Executor]:
        with ProcessPoolExecutor(max_workers=self.workers, mp_context=get_context("spawn"),
                                 initializer=initializer, initargs=initargs) as pool:
            try:
                yield pool
            except BaseException:
                pool.shutdown(cancel_futures=True)  # a failure or Ctrl-C: start no more work
                raise

    @contextlib.contextmanager
    def joblib(self) -> Iterator[int]:
        import joblib

        with joblib.parallel_config(backend="loky", n_jobs=self.workers):
            yield self.workers

    def runs_inline(self, n_tasks: int) -> bool:
        return self.workers <= 1 or n_tasks <= 1  # one worker, or one task: starting a process gains nothing


@dataclass(frozen=True)
class DaskCluster:
    """The Dask scheduler at ``address``, or without one a local cluster of ``workers`` worker processes."""

    workers: int = 1
    address: str | None = None
    name: ClassVar[str] = "dask"
    supports_initializer: ClassVar[bool] = False

    @classmethod
    def from_options(cls, workers: int, address: str | None) -> DaskCluster:
        return cls(workers, address)

    @contextlib.contextmanager
    def executor(self, initializer: Callable[..., None] | None = None, initargs: tuple = ()) -> Iterator[Executor]:
        if initializer is not None:
            raise ExecutorError(None, "a worker initializer is only supported by the local backend")
        with self._client() as client:
            with client.get_executor(pure=False) as pool:
                yield pool

    @contextlib.contextmanager
    def joblib(self) -> Iterator[int]:
        import joblib

        with self._client():
            with joblib.parallel_config(backend="dask"):
                yield -1

    def runs_inline(self, n_tasks: int) -> bool:
        return n_tasks == 0  # the cluster was asked for: even one task goes to it

    @contextlib.contextmanager
    def _client(self) -> Iterator[Any]:
        client, cluster = _dask_client(self.address, self.workers)
        try:
            yield client
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


#: The backends by the name ``--backend`` takes.
BACKENDS: dict[str, type[Backend]] = {cls.name: cls for cls in (LocalProcesses, DaskCluster)}


def backend_from(backend: str = "local", *, workers: int = 1, address: str | None = None) -> Backend:
    """The backend of the command line's ``--backend``, ``--jobs`` (``workers``) and ``--address``.

    :class:`ExecutorError`, one line, for an unknown name, fewer than one
    worker, or an address without the dask backend.
    """
    if backend not in BACKENDS:
        raise ExecutorError(None, f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    if workers < 1:
        raise ExecutorError(None, f"workers must be at least 1, got {workers}")
    return BACKENDS[backend].from_options(workers, address)


__all__ = ["BACKENDS", "Backend", "DaskCluster", "ExecutorError", "LocalProcesses", "backend_from"]
