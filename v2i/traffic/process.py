"""A traffic backend run in a child process, each step overlapped with the V2I work of its interval.

A Simulation step at ``t`` shows the lights, runs the application ticks of
``[t, t + dt)`` and steps the traffic over ``(t, t + dt]``. The ticks read
the vehicle states observed at ``t`` and the observer's views, never the
traffic backend, and the lights the step shows were set before the ticks, so
the step and the ticks do not depend on each other. :class:`TrafficProcess`
runs the backend in a child process and the Simulation starts its step
before the ticks (``overlaps_ticks``): the child moves the vehicles and reads
the states the next observation will ask for while the parent runs the
radio, the protocol and the controllers. Both do what they did in one
process, in the same order each, so a run's result is the same to the bit
(docs/performance.md, "The SUMO backend in its own process").

What it costs: one message each way per step (the step, with the lights
set since the last one, and the vehicle states read after it).
What it buys depends on the backend's share of the step: SUMO's step and
reads are a third to a half of an election run; the automaton's step is a
few per cent, less than the messages cost. It needs a second core: a sweep
that already runs one worker per core gains nothing.

Errors raised in the child (a SUMO failure, a bad junction id) are raised
in the parent at its next call that waits for the child, with the child's
message; a child that dies is a :class:`~v2i.errors.SimulationError`
naming its exit code.

A child is a fresh interpreter (``spawn``), started by the first run of a
process and kept, idle, for the next: starting one costs about half a
second (numpy, v2i and libsumo imported), a run on a kept one about a
tenth of that. Like every ``spawn`` child it imports the parent's main
module, so a script that runs a Simulation at its top level must guard it
with ``if __name__ == "__main__":`` (docs/backends.md).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import signal
import time
from collections.abc import Mapping
from typing import Any, NoReturn

import numpy as np

from ..errors import SimulationError, V2IError
from ..scenario import Scenario, Trips
from .base import TrafficCounts, TripLog, VehicleStates

#: s, how long :meth:`TrafficProcess.close` waits for the child to close the backend (and to exit).
CLOSE_TIMEOUT_S = 10.0

#: Whether runs of this process may start a child (see :func:`keep_in_process`).
_CHILDREN = True


#: Children that ran a backend and closed it, each waiting for the next (``(process, connection)``):
#: a child is started once per process (an interpreter importing numpy, v2i and libsumo, about half a
#: second) and then serves one run after another.
_IDLE: list[tuple[Any, Any]] = []

#: At most this many idle children are kept; more are ended.
MAX_IDLE = 2


def _start_child():
    """A new child: a fresh interpreter (``spawn``), so nothing the parent holds is copied into it.

    Neither numba's nor OpenBLAS's threads nor an open libsumo; and the
    same on every platform. Not the fork server of the sweeps' pool
    (:mod:`v2i.experiments.executors`), which is one per process and
    started with their modules.
    """
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_serve, args=(child,), daemon=True, name="v2i-traffic")
    proc.start()
    child.close()
    return proc, parent


def _take_child():
    """An idle child that is still alive, else a new one."""
    while _IDLE:
        proc, conn = _IDLE.pop()
        if proc.is_alive():
            return proc, conn
        conn.close()
    return _start_child()


def keep_in_process() -> None:
    """Run every traffic backend of this process in it: for a sweep's worker, whose cores are taken."""
    global _CHILDREN
    _CHILDREN = False


def can_start_children() -> bool:
    """Whether a run may start a child.

    Not after :func:`keep_in_process`, nor in a daemonic process (a Dask
    worker), which may not start one.
    """
    return _CHILDREN and not mp.current_process().daemon


def _serve(conn) -> None:  # pragma: no cover - runs in the child process
    """The child's loop: run each request on the backend of the run, in order; answer those that ask.

    A request is ``(op, args, kwargs, answer)``. ``_load`` brings the run's
    backend (a pickled copy), the parent's environment and directory, and
    loads it; ``_release`` closes it and answers the CPU time (s) the run
    took here, after which the child waits for another run. A failure of
    a request sent without waiting is kept and answered instead of the
    next request that waits (which is not run: the backend may be closed).
    """
    # Ctrl-C is the parent's to handle (it closes the run, and so this child's backend): the terminal
    # sends it to both processes.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    backend = None
    failed: BaseException | None = None
    cpu0 = 0.0
    while True:
        try:
            op, args, kwargs, answer = conn.recv()
        except (EOFError, OSError):
            break
        if op == "_release":
            try:
                if backend is not None:
                    backend.close()
            finally:
                backend, failed = None, None
                conn.send((True, time.process_time() - cpu0))
            continue
        if failed is not None:
            if answer:
                conn.send((False, failed))
                failed = None
            continue
        try:
            if op == "_signals":
                for sig in args:
                    backend.set_signal(*sig)
                out = None
            elif op == "_step":
                dt, read, signals = args
                for sig in signals:  # the lights set since the last message, before the step they show in
                    backend.set_signal(*sig)
                backend.step(dt)
                out: Any = (backend.time, backend.vehicles(**read) if read is not None else None)
            elif op == "_load":
                cpu0 = time.process_time()
                backend, env, cwd, load_args = args
                # The run's environment and directory are the parent's now, not at the child's start.
                os.environ.clear()
                os.environ.update(env)
                os.chdir(cwd)
                backend.load(*load_args)
                out = backend.time
            else:
                out = getattr(backend, op)(*args, **kwargs)
            if answer:
                conn.send((True, out))
        except BaseException as e:  # noqa: BLE001 - handed to the parent, raised there
            if answer:
                conn.send((False, _picklable(e)))
            else:
                failed = _picklable(e)
    try:
        if backend is not None:
            backend.close()
    finally:
        conn.close()


def _picklable(e: BaseException) -> BaseException:
    """``e`` if it survives pickling, else a SimulationError with its message."""
    try:
        pickle.loads(pickle.dumps(e))
        return e
    except Exception:
        return SimulationError(f"{type(e).__name__}: {e}")


class TrafficProcess:
    """``backend`` run in a child process, its steps overlapped with the ticks of their interval.

    The same :class:`~v2i.traffic.base.TrafficBackend` calls as ``backend``
    itself. ``step`` returns at once: the child steps and then reads the
    vehicle states with the arguments of the last ``vehicles`` call, which
    the next call with those arguments returns. ``set_signal`` does not wait
    for the child either: the lights set are sent with the next message
    (most often the next step's, so one message each way per step). Every
    other call waits for what was sent before it, so the calls take effect
    in the order they were made.

    Parameters
    ----------
    backend : TrafficBackend
        The backend, not loaded yet; a copy of it (pickled) runs in the child.
    """

    #: The Simulation starts a step before the ticks of its interval (see the module's docstring).
    overlaps_ticks = True

    def __init__(self, backend) -> None:
        self.backend = backend
        self.name = backend.name
        self.capabilities = frozenset(getattr(backend, "capabilities", ()))
        self._conn = None
        self._proc = None
        self._time = 0.0
        self._stepping = False
        self._read: dict[str, Any] | None = None  # the arguments of the last vehicles() call
        self._read_ahead: tuple[dict[str, Any], VehicleStates] | None = None
        self._signals: list[tuple] = []  # set_signal calls not sent yet (they go with the next message)
        #: s of CPU the child used, known once it has ended (nan before).
        self.child_cpu_s = float("nan")

    def __repr__(self) -> str:
        return f"TrafficProcess({self.backend!r})"

    def describe(self) -> dict:
        """The backend's own settings (its ``describe``)."""
        return dict(getattr(self.backend, "describe", dict)())

    # -- the child -------------------------------------------------------------
    def _require(self) -> None:
        if self._conn is None:
            raise SimulationError(f"the {self.name} process is not running (load() it first, or it was closed)")

    def _send(self, op: str, args: tuple = (), kwargs: Mapping | None = None, answer: bool = True) -> None:
        self._require()
        if self._signals and op != "_step":  # a step carries them itself
            signals, self._signals = tuple(self._signals), []
            self._send("_signals", signals, answer=False)
        try:
            self._conn.send((op, args, dict(kwargs or {}), answer))
        except OSError:  # the child is gone (a broken pipe)
            self._ended()

    def _ended(self) -> NoReturn:
        """Raise the child's death (its exit code), after closing what is left of it."""
        proc = self._proc
        proc.join(CLOSE_TIMEOUT_S)
        code = proc.exitcode
        self.close()
        raise SimulationError(
            f"the {self.name} process ended unexpectedly (exit code {code}) after t={self._time:g} s"
        ) from None

    def _answer(self) -> Any:
        try:
            ok, out = self._conn.recv()
        except (EOFError, OSError):
            self._ended()
        if not ok:
            if not isinstance(out, V2IError):
                self.close()
                raise SimulationError(f"traffic backend {self.name} failed after t={self._time:g} s: {out}") from out
            raise out
        return out

    def _call(self, op: str, *args, **kwargs) -> Any:
        self._wait()
        self._send(op, args, kwargs)
        return self._answer()

    def _wait(self) -> None:
        """Take the answer of a step in flight: the new time and the states read after it."""
        if not self._stepping:
            return
        self._stepping = False
        t, vs = self._answer()
        self._time = float(t)
        self._read_ahead = (self._read, vs) if vs is not None else None

    # -- TrafficBackend --------------------------------------------------------
    def load(self, scenario: Scenario, trips: Trips, rng: np.random.Generator) -> None:
        """Start the child with a copy of the backend and load it there (``rng``: a copy, advanced there)."""
        if self._proc is not None:
            raise SimulationError(f"this {self.name} process is running already; close() it before loading again")
        self._proc, self._conn = _take_child()
        self._send("_load", (self.backend, dict(os.environ), os.getcwd(), (scenario, trips, rng)))
        self._time = float(self._answer())

    @property
    def time(self) -> float:
        """s, current simulated time (waits for a step in flight)."""
        self._wait()
        return self._time

    def step(self, dt: float) -> None:
        """Start a step of ``dt`` seconds in the child and return; the states read after it come with it."""
        self._wait()
        self._read_ahead = None
        signals, self._signals = tuple(self._signals), []
        self._send("_step", (dt, self._read, signals))
        self._stepping = True

    def vehicles(self, columns: frozenset[str] | None = None, *, equipped_only: bool = False) -> VehicleStates:
        """Vehicles in the network now (those read after the last step when asked for as last time)."""
        self._wait()
        read = {"columns": columns, "equipped_only": equipped_only}
        if self._read_ahead is not None and self._read_ahead[0] == read:
            return self._read_ahead[1]
        self._read = read
        vs = self._call("vehicles", **read)
        self._read_ahead = (read, vs)
        return vs

    def set_signal(self, junction: str, state: Mapping[str, str], links: str | None = None) -> None:
        """Show ``state`` at ``junction`` (sent with the next message; a failure is raised at the next call that waits)."""
        self._require()
        self._signals.append((junction, dict(state), links))

    def signal_state(self, junction: str) -> str:
        """The backend's ``signal_state`` (SUMO's state string of ``junction``)."""
        return self._call("signal_state", junction)

    def counts(self) -> TrafficCounts:
        """Vehicles inserted, ended, running and waiting so far."""
        return self._call("counts")

    def trip_log(self) -> TripLog:
        """Insertion and arrival times (s) of every trip so far."""
        return self._call("trip_log")

    def close(self) -> None:
        """Close the backend in the child, which then waits for another run; safe to call twice."""
        conn, proc = self._conn, self._proc
        self._conn = self._proc = None
        stepping, self._stepping = self._stepping, False
        if conn is None:
            return
        released = False
        try:
            if stepping and conn.poll(CLOSE_TIMEOUT_S):  # a step's answer nobody asks for now
                conn.recv()
            conn.send(("_release", (), {}, True))
            if conn.poll(CLOSE_TIMEOUT_S):
                self.child_cpu_s = float(conn.recv()[1])
                released = True
        except (EOFError, OSError, ValueError):
            pass
        if released and proc.is_alive() and len(_IDLE) < MAX_IDLE:
            _IDLE.append((proc, conn))
            return
        conn.close()
        proc.join(CLOSE_TIMEOUT_S)
        if proc.is_alive():  # pragma: no cover - a child stuck in the backend
            proc.terminate()
            proc.join()
