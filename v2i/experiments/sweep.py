"""Run an :class:`~v2i.experiments.spec.Experiment` into a :class:`~v2i.experiments.store.Store`.

:func:`run_sweep` checks every run first (nothing starts if one is wrong),
skips the runs the store already holds as done, submits the rest to an
executor, and writes each outcome from this (the parent) process as soon as
it arrives, one transaction per run. Killing the sweep at any moment loses
at most the runs in flight; the next call with the same experiment and store
runs exactly those that are missing.

A run that raises is recorded as ``failed`` with its error and the sweep goes
on. A worker process that dies mid-run (killed, out of memory) breaks the
local pool and every run in flight with it; the pool is restarted and those
runs are rerun one at a time, so that a run that kills its worker again
while alone is known to be the culprit: after ``max_attempts`` such deaths
it is recorded as failed, and the innocent runs complete normally.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import importlib.metadata
import platform
import subprocess
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import attrs

from .. import __version__
from ..config import RunConfig
from .executors import RunExecutor, make_executor
from .progress import Progress
from .spec import Experiment
from .store import Store

Runner = Callable[[RunConfig], Any]


@attrs.frozen
class Task:
    """What a worker receives: the run and, optionally, the function that runs it."""

    config: RunConfig
    runner: Runner | None = None


def _default_runner() -> Runner:
    from ..resolve import run_config

    return run_config


def execute(task: Task | RunConfig) -> dict[str, Any]:
    """Run one configuration in this process and return its outcome (never raises for a run error).

    The outcome is a plain dict (picklable, JSON-ready): ``status`` (``done``
    or ``failed``), ``result`` (``Result.to_dict()``), ``error`` (type,
    message and the innermost frames), ``wall_time_s``, ``params`` (the full
    V2IParams set the run used) and ``provenance``.
    """
    if isinstance(task, RunConfig):
        task = Task(task)
    cfg = task.config
    start = time.perf_counter()
    outcome: dict[str, Any] = {"status": "failed", "result": None, "error": None, "params": None}
    try:
        outcome["params"] = cfg.v2i_params().to_dict()
        runner = task.runner or _default_runner()
        result = runner(cfg)
        outcome["result"] = result.to_dict() if hasattr(result, "to_dict") else dict(result)
        outcome["status"] = "done"
    except Exception as e:  # noqa: BLE001 - a failing run is data, the sweep goes on
        tb = traceback.extract_tb(e.__traceback__)[-3:]
        where = " <- ".join(f"{Path(f.filename).name}:{f.lineno}" for f in reversed(tb))
        outcome["error"] = f"{type(e).__name__}: {e}" + (f" [{where}]" if where else "")
    outcome["wall_time_s"] = time.perf_counter() - start
    outcome["provenance"] = provenance()
    return outcome


# -- provenance -------------------------------------------------------------------


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """Commit of the v2i source tree (``+dirty`` when modified), or None outside a git checkout."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        sha = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return sha + ("+dirty" if dirty else "")


@functools.lru_cache(maxsize=1)
def provenance() -> dict[str, Any]:
    """Versions and platform of the process that runs (computed once per process)."""
    import numpy

    return {
        "v2i": __version__,
        "git_commit": git_commit(),
        "sumo": _version("eclipse-sumo") or _version("libsumo"),
        "numpy": numpy.__version__,
        "numpy_simd": numpy_simd(),
        "numba": _version("numba"),
        "blas": blas_library(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "hostname": platform.node(),
    }


def numpy_simd() -> str:
    """The SIMD targets numpy dispatches to on this CPU (e.g. ``X86_V3 X86_V4``), ``?`` if it does not say.

    numpy's float64 ``exp``, ``log1p``, ``power`` ... have their own
    implementations on some targets (AVX-512 on x86), so the last bits of
    their results, and of a run's float summaries, depend on them
    (docs/reproducibility.md).
    """
    try:  # the names np.show_runtime reads
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:
        return "?"
    return " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f)) or "baseline"


def blas_library() -> str:
    """The BLAS of numpy as threadpoolctl sees it (e.g. ``openblas 0.3.31 SkylakeX``): its kernels' sums differ by CPU.

    scipy ships a BLAS of its own; numpy's is the one loaded from numpy's
    package (``numpy.libs``, ``numpy/.dylibs``), else the first listed.
    """
    from threadpoolctl import threadpool_info

    libs = [lib for lib in threadpool_info() if lib.get("user_api") == "blas"]
    if not libs:
        return "?"
    lib = next((x for x in libs if "numpy" in str(x.get("filepath", ""))), libs[0])
    return " ".join(str(lib.get(k)) for k in ("internal_api", "version", "architecture") if lib.get(k))


# -- the sweep --------------------------------------------------------------------


@attrs.frozen(kw_only=True)
class SweepReport:
    """What a sweep did.

    Attributes
    ----------
    total : int
        Runs of the experiment.
    skipped : int
        Already done in the store before this sweep.
    done, failed : int
        Runs finished by this sweep, by status.
    failures : tuple of (RunConfig, str)
        Each failed run and its error.
    wall_time_s : float
        s, wall time of this sweep.
    executor : dict
        Description of the executor (kind, workers...).
    """

    total: int
    skipped: int
    done: int
    failed: int
    failures: tuple[tuple[RunConfig, str], ...]
    wall_time_s: float
    executor: Mapping[str, Any]

    @property
    def ok(self) -> bool:
        """Whether no run failed."""
        return self.failed == 0

    def summary(self, limit: int = 10) -> str:
        """Multi-line summary of the failures (empty when none)."""
        if not self.failures:
            return ""
        lines = [f"{self.failed} of {self.total} runs failed:"]
        for cfg, error in self.failures[:limit]:
            lines.append(f"  {describe_run(cfg)}: {error}")
        if len(self.failures) > limit:
            lines.append(f"  ... and {len(self.failures) - limit} more (v2i results STORE --csv lists them)")
        return "\n".join(lines)


def describe_run(cfg: RunConfig, names: tuple[str, ...] | None = None) -> str:
    """One line naming a run: ``name=value`` of ``names`` and the seed.

    By default: the scenario, the layers, the demand settings and the parameters set (None values left out;
    the default protocol ``paper`` goes unsaid).
    """
    d = cfg.to_dict()
    params = d.pop("params")
    d.update(params)
    keys = names or (
        "scenario",
        "traffic",
        "comm",
        "protocol",
        "attack",
        "defence",
        "controller",
        "demand",
        "penetration",
        "equipped_junctions",
        *params,
    )
    if not names and d.get("protocol") == "paper":  # the default protocol goes unsaid
        keys = tuple(k for k in keys if k != "protocol")
    parts = [f"{k}={d[k]}" for k in keys if d.get(k) is not None]
    return ", ".join(parts + [f"seed={cfg.seed}"])


def run_sweep(
    experiment: Experiment,
    store: Store | str | Path,
    *,
    executor: RunExecutor | cf.Executor | str | None = None,
    workers: int | None = None,
    dask: str | None = None,
    runner: Runner | None = None,
    progress: Progress | bool | None = None,
    retry_failed: bool = True,
    max_attempts: int = 2,
) -> SweepReport:
    """Run every missing run of ``experiment`` and record it in ``store``.

    Parameters
    ----------
    experiment : Experiment
    store : Store or path
        Opened (and checked) before anything runs.
    executor : "pool" (default), "sequential", a RunExecutor or a concurrent.futures.Executor
    workers : int or None
        Processes of the local pool / the Dask LocalCluster (None: the cores).
    dask : str or None
        ``"local"`` or a scheduler address: run on Dask instead.
    runner : callable or None
        ``RunConfig -> Result`` (or dict); None: :func:`v2i.resolve.run_config`.
        Must be picklable (a module-level function) for process executors.
    progress : Progress, bool or None
        A progress reporter; True/None: automatic (bar on a terminal, lines
        otherwise), False: silent.
    retry_failed : bool
        Run again the runs the store holds as failed (default). Done runs are
        always skipped.
    max_attempts : int
        Times a run may kill its worker process while running alone before
        it is recorded as failed (runs in flight when a worker dies are
        rerun one at a time, so the death is charged to the right run).

    Returns
    -------
    SweepReport

    Raises
    ------
    ConfigError, UnknownBackend
        A bad parameter or an incompatible store; raised before any run starts.
    """
    runs = experiment.check()
    own_store = not isinstance(store, Store)
    db = Store(store) if own_store else store
    try:
        statuses = db.statuses()
        skip = {k for k, st in statuses.items() if st == "done" or (st == "failed" and not retry_failed)}
        todo = [c for c in runs if (c.key(), c.seed) not in skip]
        ex, own_ex = make_executor(executor, workers=workers, dask=dask)
        try:
            return _Driver(experiment, db, ex, runner, max_attempts).run(runs, todo, progress)
        finally:
            if own_ex:
                ex.close()
    finally:
        if own_store:
            db.close()


class _Driver:
    """Keeps the executor busy with the runs to do, records each outcome, and survives dying workers.

    Runs that were in flight when a worker died are *suspects*: any of them
    may be the culprit, so each is rerun alone. A death then is charged to
    that run only, and innocent runs that shared the broken pool never fail.
    """

    def __init__(
        self, experiment: Experiment, db: Store, ex: RunExecutor, runner: Runner | None, max_attempts: int
    ) -> None:
        self.experiment, self.db, self.ex, self.runner, self.max_attempts = experiment, db, ex, runner, max_attempts
        self.pending: list[RunConfig] = []
        self.suspects: list[RunConfig] = []
        self.attempts: dict[tuple[str, int], int] = {}
        self.deaths: dict[tuple[str, int], int] = {}
        self.in_flight: dict[cf.Future, tuple[RunConfig, bool]] = {}  # future -> (run, submitted alone)
        self.done = self.failed = 0
        self.failures: list[tuple[RunConfig, str]] = []

    def run(self, runs: list[RunConfig], todo: list[RunConfig], progress: Progress | bool | None) -> SweepReport:
        """Run ``todo`` (the runs of ``runs`` the store lacks) and report on all of ``runs``."""
        start = time.perf_counter()
        self.bar = progress if isinstance(progress, Progress) else Progress(len(runs), enabled=progress is not False)
        self.bar.start(total=len(runs), skipped=len(runs) - len(todo))
        self.pending = list(reversed(todo))  # pop() from the end keeps submission in experiment order
        try:
            self._submit_more()
            self._show()
            while self.in_flight:
                finished, _ = cf.wait(list(self.in_flight), return_when=cf.FIRST_COMPLETED)
                if self._collect(finished):
                    self._recover_broken_pool()
                self._submit_more()
                self._show()
        finally:
            for fut in self.in_flight:
                fut.cancel()
            self.bar.close()
        return SweepReport(
            total=len(runs),
            skipped=len(runs) - len(todo),
            done=self.done,
            failed=self.failed,
            failures=tuple(self.failures),
            wall_time_s=time.perf_counter() - start,
            executor=self.ex.describe(),
        )

    def _show(self) -> None:
        self.bar.update(done=self.done, failed=self.failed, running=len(self.in_flight))

    def _submit(self, cfg: RunConfig, alone: bool) -> bool:
        """Submit one run; False if the pool was found broken instead (the run goes back to its queue)."""
        try:
            fut = self.ex.submit(execute, Task(cfg, self.runner))
        except Exception as e:
            if not self.ex.is_worker_loss(e):
                raise
            # A worker died after the last wait returned, so the pool refuses new work
            # before any future has said it broke: recover now; this run never started.
            self._recover_broken_pool()
            if alone:
                self.suspects.insert(0, cfg)
            else:
                self.pending.append(cfg)
            return False
        k = (cfg.key(), cfg.seed)
        self.attempts[k] = self.attempts.get(k, 0) + 1
        self.in_flight[fut] = (cfg, alone)
        return True

    def _submit_more(self) -> None:
        while True:
            if self.suspects:
                # suspects run alone, on a pool with nothing else in flight
                if self.in_flight or self._submit(self.suspects.pop(0), alone=True):
                    return
            elif not self.pending or len(self.in_flight) >= self.ex.capacity:
                return
            else:
                self._submit(self.pending.pop(), alone=False)

    def _collect(self, finished: Iterable[cf.Future]) -> bool:
        """Record the finished futures' outcomes; True if one of them lost its worker (the pool is broken)."""
        broken = False
        for fut in finished:
            cfg, alone = self.in_flight.pop(fut)
            try:
                outcome = fut.result()
            except Exception as e:  # noqa: BLE001 - the executor's error becomes the run's outcome
                if self.ex.is_worker_loss(e):
                    broken = True
                    self._lost(cfg, alone, e)
                    continue
                outcome = {"status": "failed", "error": f"{type(e).__name__}: {e}", "result": None}
            self._finish(cfg, outcome)
        return broken

    def _recover_broken_pool(self) -> None:
        # Every task in flight on a broken pool fails with it: those that had
        # not finished become suspects, rerun alone.
        for fut, (cfg, alone) in list(self.in_flight.items()):
            self.in_flight.pop(fut)
            if not fut.done() or _is_loss(self.ex, fut):
                self._lost(cfg, alone, BrokenProcessPool("the pool broke while this run was in flight"))
            elif fut.exception() is not None:
                e = fut.exception()
                self._finish(cfg, {"status": "failed", "error": f"{type(e).__name__}: {e}", "result": None})
            else:
                self._finish(cfg, fut.result())
        self.bar.note("a worker process died; restarting the pool, rerunning the runs in flight one by one")
        self.ex.restart()

    def _finish(self, cfg: RunConfig, outcome: Mapping[str, Any]) -> None:
        self.db.record(
            cfg,
            status=outcome["status"],
            result=outcome.get("result"),
            error=outcome.get("error"),
            wall_time_s=outcome.get("wall_time_s"),
            provenance=outcome.get("provenance"),
            params=outcome.get("params"),
            experiment=self.experiment.name,
            attempts=self.attempts[(cfg.key(), cfg.seed)],
        )
        if outcome["status"] == "done":
            self.done += 1
        else:
            self.failed += 1
            self.failures.append((cfg, outcome.get("error") or "unknown error"))
            self.bar.note(f"failed: {describe_run(cfg)}: {outcome.get('error')}")

    def _lost(self, cfg: RunConfig, alone: bool, exc: BaseException) -> None:
        """A run whose worker died: a suspect to rerun alone, or failed after ``max_attempts`` deaths alone."""
        k = (cfg.key(), cfg.seed)
        if not alone:
            self.suspects.append(cfg)
            return
        self.deaths[k] = self.deaths.get(k, 0) + 1
        if self.deaths[k] < self.max_attempts:
            self.suspects.insert(0, cfg)
            return
        self._finish(
            cfg,
            {
                "status": "failed",
                "result": None,
                "error": f"worker process died {self.deaths[k]} times running this configuration alone ({exc})",
            },
        )


def _is_loss(ex: RunExecutor, fut: cf.Future) -> bool:
    exc = fut.exception()
    return exc is not None and ex.is_worker_loss(exc)


__all__ = ["SweepReport", "Task", "describe_run", "execute", "git_commit", "provenance", "run_sweep"]
