"""Pool processes end with the sweep that started them, even when it is killed.

A sweep killed with SIGKILL runs no clean-up, and nothing in
:mod:`multiprocessing` tells its fork server or the workers forked from it:
the server exits only once every holder of its "alive" pipe (the workers
included) has gone, and a worker holds the write ends of the pool's queues
itself, so it waits for work forever. Two guards close that gap:

* the fork server imports this module first (it is in the pool's preload
  list); when it finds that it is a direct child of the sweep named by
  :data:`SWEEP_PID_ENV`, it asks Linux to SIGKILL it when that parent dies
  (``prctl(PR_SET_PDEATHSIG)``, see prctl(2));
* every worker runs :func:`exit_with_sweep` in the pool's initializer: the
  same request towards its own parent (the fork server) on Linux, and on
  every platform a daemon thread that ends the worker within
  :data:`POLL_INTERVAL` seconds once the sweep's process is gone.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

#: Environment variable naming the sweep's process id to the fork server.
SWEEP_PID_ENV = "V2I_SWEEP_PID"
#: s, how often a worker checks that the sweep's process is still alive.
POLL_INTERVAL = 0.5
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent() -> bool:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux only).

    Returns
    -------
    bool
        Whether the request was made.
    """
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is ours to signal."""
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, PermissionError):  # gone, or the pid now belongs to someone else
        return False
    return True


def _watch(pid: int, interval: float) -> None:
    while process_alive(pid):
        time.sleep(interval)
    os._exit(1)


def exit_with_sweep(sweep_pid: int, interval: float = POLL_INTERVAL) -> None:
    """Pool-worker initializer: end this worker when the sweep ``sweep_pid`` dies."""
    die_with_parent()
    threading.Thread(target=_watch, args=(sweep_pid, interval), name="v2i-sweep-watch", daemon=True).start()


# Imported by the fork server through the pool's preload list (the server has
# imported multiprocessing.forkserver to run at all): tie the server to the
# sweep that started it, and nothing else (the sweep itself imports this
# module too, and so may another program it starts, which inherits the
# environment: neither is a fork server).
# The sweep may have died before the request was made (a parent's death
# after it is signalled, one before is not): then the parent is no longer
# the sweep, and the server ends at once.
_sweep = os.environ.get(SWEEP_PID_ENV, "")
if "multiprocessing.forkserver" in sys.modules and _sweep.isdigit():
    if os.getppid() == int(_sweep):
        die_with_parent()
    if not process_alive(int(_sweep)):
        os._exit(1)
