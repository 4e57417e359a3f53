"""Runners for the sweep tests: the real ``run_config``, plus faults injected around it.

They are module-level functions (or partials of them) so that the process
pool and Dask can pickle them by reference.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

from v2i.config import RunConfig
from v2i.resolve import run_config


def kill_once(cfg: RunConfig, *, marker: str, seed: int, penetration: float):
    """SIGKILL the process running the matching run, the first time only (``marker`` records it)."""
    if cfg.seed == seed and cfg.penetration == penetration:
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass
        else:
            os.write(fd, str(os.getpid()).encode())
            os.close(fd)
            os.kill(os.getpid(), signal.SIGKILL)
    return run_config(cfg)


def always_killed(cfg: RunConfig, *, penetration: float):
    """SIGKILL the process of every run with this penetration (a run that cannot complete)."""
    if cfg.penetration == penetration:
        os.kill(os.getpid(), signal.SIGKILL)
    return run_config(cfg)


def fail_at(cfg: RunConfig, *, penetration: float):
    """Raise for the runs with this penetration, run the others for real."""
    if cfg.penetration == penetration:
        raise RuntimeError(f"injected failure at penetration {penetration}")
    return run_config(cfg)


def fail_half(cfg: RunConfig):
    """Raise at penetration 0.5 (for the CLI's --runner), run the others for real."""
    return fail_at(cfg, penetration=0.5)


def marker_pid(marker: str) -> int:
    return int(Path(marker).read_text())


def canonical_rows(store) -> list[tuple]:
    """A store's rows without what may differ between executors (wall time, timestamps, host)."""
    out = []
    for r in store.rows():
        result = dict(r["result"] or {})
        result.pop("wall_time_s", None)
        out.append((r["config_key"], r["seed"], r["status"], r["error"], r["config"], r["params"], result))
    return sorted(out, key=lambda t: (t[0], t[1]))


def kernels_loaded(_arg=None) -> tuple[bool, int]:
    """Whether this process has numba imported, and how many statistical-radio kernels it holds compiled."""
    import sys

    if "numba" not in sys.modules:
        return False, 0
    from v2i.comm import statkernels

    n = sum(1 for f in vars(statkernels).values() if getattr(f, "overloads", None))
    return True, n
