"""Where the runs of a sweep execute: in-process, a local process pool, Dask, any Executor.

Every executor here exposes the same small interface to the sweep
(:class:`RunExecutor`): ``submit(fn, arg) -> concurrent.futures.Future``, a
``capacity`` (how many runs may be in flight), ``is_worker_loss(exc)`` (an
exception that means the process running the task died, not that the run
failed) and ``restart()`` (bring the pool back after such a loss).

* :class:`Sequential` runs in the calling process (debugging, profiling).
* :class:`LocalPool` is the default: a :class:`~concurrent.futures.ProcessPoolExecutor`
  with ``max_tasks_per_child=1``, so every run gets a fresh process (one
  libsumo per process, no state carried from one run to the next), started
  by a fork server (cheap: the server has v2i, numpy and numba imported and
  the compiled kernels loaded already, :mod:`v2i.experiments.warm`) or
  by spawn where there is no fork server. A worker killed mid-run breaks the
  pool (``BrokenProcessPool`` for every task in flight); the sweep then calls
  :meth:`LocalPool.restart` and resubmits those tasks. The fork server and
  every worker end with the sweep (:mod:`v2i.experiments.orphans`), so a
  sweep killed with SIGKILL leaves no process behind.
* :class:`DaskExecutor` runs on Dask distributed: ``"local"`` starts a
  :class:`distributed.LocalCluster` of single-threaded worker processes, an
  address (``tcp://host:8786``) connects to a running scheduler. A worker lost
  mid-run is handled by the scheduler itself, which reschedules the tasks it
  held on another worker, up to ``distributed.scheduler.allowed-failures``
  times (then the future raises ``KilledWorker``, which the sweep records as a
  failed run).
* :class:`ExternalExecutor` wraps any :class:`concurrent.futures.Executor` the
  caller owns (it is not shut down by the sweep).

References
----------
* ProcessPoolExecutor, ``max_tasks_per_child`` (Python >= 3.11) and
  ``mp_context``: https://docs.python.org/3/library/concurrent.futures.html#processpoolexecutor
* LocalCluster (``n_workers``, ``threads_per_worker``, ``processes``):
  https://docs.dask.org/en/stable/deploying-python.html#localcluster
* ``Client.submit(func, *args, key=, pure=, retries=)``; ``pure=False`` gives
  every submission its own key, so a resubmitted run is computed again and
  not served from an earlier (failed) future:
  https://distributed.dask.org/en/stable/api.html#distributed.Client.submit
* Worker loss and ``allowed-failures`` ("suspicious" tasks are rescheduled,
  ``KilledWorker`` past the limit):
  https://distributed.dask.org/en/stable/killed.html
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import sys
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from ..errors import BackendUnavailable, ConfigError
from . import orphans


class RunExecutor(Protocol):
    """What the sweep needs from an executor."""

    name: str
    capacity: int

    def submit(self, fn: Callable[[Any], Any], arg: Any) -> cf.Future:
        """Start ``fn(arg)``; a :class:`concurrent.futures.Future` of its result."""
        ...

    def is_worker_loss(self, exc: BaseException) -> bool:
        """Whether ``exc`` means a worker process died (the run is suspect, not failed)."""
        ...

    def restart(self) -> None:
        """Replace a broken pool so that the sweep can go on."""
        ...

    def describe(self) -> dict[str, Any]:
        """The executor's provenance for the store (name, workers, ...)."""
        ...

    def close(self) -> None:
        """Release the workers (waits for the runs in flight where the executor can)."""
        ...


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


class Sequential:
    """Runs each task at once in the calling process (``submit`` blocks)."""

    name = "sequential"
    capacity = 1

    def submit(self, fn, arg) -> cf.Future:
        """Run ``fn(arg)`` now, in this process; a completed Future (its result or its exception)."""
        fut: cf.Future = cf.Future()
        fut.set_running_or_notify_cancel()
        try:
            fut.set_result(fn(arg))
        except Exception as e:  # noqa: BLE001 - handed to the sweep like any executor's error
            fut.set_exception(e)
        # KeyboardInterrupt / SystemExit propagate: an interrupted sweep stops, it records nothing
        return fut

    def is_worker_loss(self, exc: BaseException) -> bool:
        """False: there is no worker process to lose."""
        return False

    def restart(self) -> None:
        """Nothing to restart."""
        pass

    def describe(self) -> dict[str, Any]:
        """``{"executor": "sequential", "workers": 1}``."""
        return {"executor": self.name, "workers": 1}

    def close(self) -> None:
        """Nothing to release."""
        pass


def _mp_context():
    # A fork server forks each worker from a clean, single-threaded server
    # process (forking the sweep's own process, which has threads, is unsafe);
    # spawn is the portable fallback.
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


#: Modules the fork server imports once, so each fresh worker starts warm.
PRELOAD = [
    "v2i.experiments.orphans",
    "numpy",
    "scipy.stats",
    "v2i",
    "v2i.config",
    "v2i.experiments.sweep",
    "v2i.simulation",
    # last: imports numba and runs a few seconds of simulation, so each worker
    # starts with the compiled kernels loaded (see v2i.experiments.warm)
    "v2i.experiments.warm",
]


def _init_worker(sweep_pid: int) -> None:
    """A pool worker's start: end with the sweep, and run SUMO in this process.

    The pool runs one worker per core already, so a child process per run
    (``traffic.process``) would only take a core from another worker; the
    result is the same either way.
    """
    orphans.exit_with_sweep(sweep_pid)
    from ..traffic.process import keep_in_process

    keep_in_process()


class LocalPool:
    """A local process pool, one fresh process per run.

    Parameters
    ----------
    workers : int or None
        Processes running at once (None: the number of cores).
    """

    name = "pool"

    def __init__(self, workers: int | None = None) -> None:
        if workers is None:
            workers = default_workers()
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"--workers must be an integer >= 1, got {workers!r}")
        self.capacity = workers
        self._ctx = _mp_context()
        if self._ctx.get_start_method() == "forkserver":
            # read by the fork server when it imports v2i.experiments.orphans
            os.environ[orphans.SWEEP_PID_ENV] = str(os.getpid())
            self._ctx.set_forkserver_preload(PRELOAD)
        self._pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        kwargs: dict[str, Any] = {
            "max_workers": self.capacity,
            "mp_context": self._ctx,
            "initializer": _init_worker,
            "initargs": (os.getpid(),),
        }
        if sys.version_info >= (3, 11):
            kwargs["max_tasks_per_child"] = 1
        return cf.ProcessPoolExecutor(**kwargs)

    def submit(self, fn, arg) -> cf.Future:
        """Start ``fn(arg)`` on the process pool; its Future."""
        return self._pool.submit(fn, arg)

    def is_worker_loss(self, exc: BaseException) -> bool:
        """Whether ``exc`` is a broken pool (a worker died)."""
        return isinstance(exc, BrokenProcessPool)

    def restart(self) -> None:
        """Shut the broken pool down and start a new one with the same workers."""
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new_pool()

    def worker_pids(self) -> list[int]:
        """PIDs of the pool's live worker processes (for monitoring)."""
        return [p.pid for p in list(getattr(self._pool, "_processes", {}).values()) if p.is_alive()]

    def describe(self) -> dict[str, Any]:
        """Name, number of workers and multiprocessing start method."""
        return {"executor": self.name, "workers": self.capacity, "start_method": self._ctx.get_start_method()}

    def close(self) -> None:
        """Shut the pool down, cancelling what has not started."""
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Dask distributed: a LocalCluster (``"local"``) or a running scheduler (its address).

    Parameters
    ----------
    address : str
        ``"local"`` or a scheduler address such as ``tcp://host:8786``.
    workers : int or None
        Worker processes of the LocalCluster (None: the number of cores);
        ignored with an address (the cluster decides).
    retries : int
        Extra attempts of a task whose function raised (``Client.submit``'s
        ``retries``). Runs catch their own errors, so this covers failures
        of the Dask machinery around them; a lost worker is rescheduled by
        the scheduler regardless.
    """

    name = "dask"

    def __init__(self, address: str = "local", workers: int | None = None, *, retries: int = 1) -> None:
        try:
            import distributed
        except ImportError as e:
            raise BackendUnavailable("the Dask executor needs dask.distributed: pip install 'v2i[dask]'") from e
        self.address = address
        self.retries = retries
        self._cluster = None
        if address == "local":
            n = default_workers() if workers is None else workers
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ConfigError(f"--workers must be an integer >= 1, got {n!r}")
            # One thread per worker process: a run is single-threaded Python
            # (and libsumo allows one simulation per process).
            self._cluster = distributed.LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
            )
            self._client = distributed.Client(self._cluster)
        else:
            if "://" not in address and ":" not in address:
                raise ConfigError(
                    f"--dask must be 'local' or a scheduler address like tcp://host:8786, got {address!r}"
                )
            try:
                self._client = distributed.Client(address, timeout="10s")
            except OSError as e:
                raise ConfigError(f"--dask: cannot reach the Dask scheduler at {address!r} ({e})") from e
        self._distributed = distributed

    @property
    def client(self):
        """The ``distributed.Client`` of the cluster."""
        return self._client

    @property
    def capacity(self) -> int:
        """Runs the cluster can run at once: its total worker threads (at least 1)."""
        # Total threads of the cluster: as many runs in flight as it can run at once.
        return max(1, sum(self._client.nthreads().values()))

    def submit(self, fn, arg) -> cf.Future:
        """Submit ``fn(arg)`` to the cluster (``pure=False``, with ``retries``); a stdlib Future of it."""
        dfut = self._client.submit(fn, arg, pure=False, retries=self.retries)
        fut: cf.Future = cf.Future()
        fut.set_running_or_notify_cancel()

        def relay(done) -> None:
            # Runs on the client's thread; hands the outcome to a stdlib Future
            # so the sweep can wait on Dask and local futures alike.
            try:
                fut.set_result(done.result())
            except Exception as e:  # noqa: BLE001 - e.g. KilledWorker, recorded as the run's failure
                fut.set_exception(e)

        fut._dask_future = dfut  # keeps the Dask future (and so its task) alive until done
        dfut.add_done_callback(relay)
        return fut

    def is_worker_loss(self, exc: BaseException) -> bool:
        """False: Dask's scheduler already retried a run whose worker died (``KilledWorker``)."""
        # KilledWorker: the scheduler already retried allowed-failures times;
        # another resubmission would most likely kill another worker.
        return False

    def restart(self) -> None:
        """Nothing to restart: Dask replaces lost workers itself."""
        pass

    def describe(self) -> dict[str, Any]:
        """Name, address, scheduler, number of workers and threads."""
        info = self._client.scheduler_info()
        return {
            "executor": self.name,
            "address": self.address,
            "scheduler": info.get("address"),
            "workers": len(info.get("workers", {})),
            "threads": self.capacity,
            "dask_version": self._distributed.__version__,
        }

    def close(self) -> None:
        """Close the client, and the cluster if this executor started it."""
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


class ExternalExecutor:
    """Any :class:`concurrent.futures.Executor` owned by the caller (never shut down here).

    Parameters
    ----------
    executor : concurrent.futures.Executor
    capacity : int or None
        Runs in flight at once (None: the executor's ``_max_workers`` if it
        has one, else the number of cores).
    """

    name = "external"

    def __init__(self, executor: cf.Executor, capacity: int | None = None) -> None:
        self._executor = executor
        self.capacity = capacity or int(getattr(executor, "_max_workers", 0) or default_workers())

    def submit(self, fn, arg) -> cf.Future:
        """Start ``fn(arg)`` on the caller's executor; its Future."""
        return self._executor.submit(fn, arg)

    def is_worker_loss(self, exc: BaseException) -> bool:
        """Whether ``exc`` is a broken process pool (a worker died)."""
        return isinstance(exc, BrokenProcessPool)

    def restart(self) -> None:
        """Raise BackendUnavailable: the caller's broken pool cannot be restarted from the sweep."""
        raise BackendUnavailable(
            "a worker of the caller's executor died and the pool is broken; it cannot be restarted from the sweep"
        )

    def describe(self) -> dict[str, Any]:
        """The executor's class and number of workers."""
        return {
            "executor": f"{type(self._executor).__module__}.{type(self._executor).__qualname__}",
            "workers": self.capacity,
        }

    def close(self) -> None:
        """Nothing: the caller owns the executor and closes it."""
        pass


def make_executor(
    executor: RunExecutor | cf.Executor | str | None = None,
    *,
    workers: int | None = None,
    dask: str | None = None,
) -> tuple[RunExecutor, bool]:
    """Resolve the executor arguments of :func:`~v2i.experiments.sweep.run_sweep`.

    Returns
    -------
    (executor, owned)
        ``owned`` is True when the sweep created it and must close it.
    """
    if dask is not None:
        if executor is not None:
            raise ConfigError("give either an executor or --dask, not both")
        return DaskExecutor(dask, workers), True
    if executor is None or executor == "pool":
        return LocalPool(workers), True
    if executor == "sequential":
        return Sequential(), True
    if isinstance(executor, str):
        raise ConfigError(f"executor must be 'pool', 'sequential' or an Executor, got {executor!r}")
    if isinstance(executor, cf.Executor):
        return ExternalExecutor(executor, workers), False
    if all(hasattr(executor, a) for a in ("submit", "capacity", "is_worker_loss", "restart")):
        return executor, False
    raise ConfigError(f"not an executor: {executor!r}")
