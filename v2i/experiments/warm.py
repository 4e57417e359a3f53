"""Warm the local pool's fork server, so that each fresh worker starts with compiled kernels loaded.

Every run of a sweep on the local pool gets a fresh process, forked from
the pool's fork server (:mod:`v2i.experiments.executors`). What the server
has imported and loaded, each worker has from its first instruction; what
it has not, each worker pays for again. The statistical radio, the paper
protocol, the batch election and the automaton use numba kernels compiled
once into numba's on-disk cache (``cache=True``), but importing numba and
loading a cached kernel into the process are paid per process: about 1 to
2 s of CPU per run (more where Python writes no bytecode cache), a fifth
of a short grid run. On a sweep of 200 runs on two cores that is minutes.

The fork server imports this module through the pool's preload list
(:data:`v2i.experiments.executors.PRELOAD`). It imports numba, then runs
:data:`WARM_RUNS`, a few seconds of simulated time on the built-in
automaton, which call each kernel once. Nothing of those runs is kept but
the loaded code: results depend only on each run's own configuration and
seed (the kernels give the numpy code's results, bit for bit; see
``docs/performance.md``). SUMO is never started here: libsumo holds one
simulation per process, which a forked worker must own alone.

A warm-up that fails (numba missing, an exception) is skipped, with a
warning: the workers then load what they need themselves, as before.
Set ``V2I_WARM_POOL=0`` (or ``false``, ``no``, ``off``) to skip it.
"""

from __future__ import annotations

import os
import sys
import warnings

#: Environment variable: ``0``, ``false``, ``no`` or ``off`` (any case) skips the warm-up.
WARM_ENV = "V2I_WARM_POOL"
_OFF = frozenset({"0", "false", "no", "off"})


def enabled() -> bool:
    """Whether :data:`WARM_ENV` leaves the warm-up on (unset: on)."""
    return os.environ.get(WARM_ENV, "1").strip().lower() not in _OFF


#: Short runs whose kernels every worker should find loaded:
#: the automaton with the statistical radio, the paper protocol and the
#: election; the same on the ideal channel (its own kernels, which run
#: where numba is loaded); the same with broadcast safety messages; the
#: fixed cycle.
WARM_RUNS = (
    dict(scenario="grid", traffic="ca", comm="statistical", controller="election", penetration=0.8, duration=20.0),
    dict(scenario="grid", traffic="ca", comm="ideal", controller="election", penetration=0.8, duration=10.0),
    dict(
        scenario="single-junction",
        traffic="ca",
        comm="statistical",
        protocol="bsm",
        controller="election",
        penetration=0.8,
        duration=10.0,
    ),
    dict(scenario="grid", traffic="ca", controller="fixed", penetration=0.0, duration=10.0),
)


def warm() -> bool:
    """Import numba and run :data:`WARM_RUNS` once in this process.

    Returns
    -------
    bool
        Whether every warm-up run completed.
    """
    try:
        import numba  # noqa: F401  (the kernels run only once numba is loaded)

        from v2i.config import RunConfig
        from v2i.resolve import run_config

        for kwargs in WARM_RUNS:
            run_config(RunConfig(seed=0, **kwargs))
    except Exception as exc:  # noqa: BLE001 - a failed warm-up must never stop the pool
        warnings.warn(f"v2i: the pool's warm-up was skipped ({exc!r})", RuntimeWarning, stacklevel=1)
        return False
    return True


# Only the fork server warms itself on import (it has imported
# multiprocessing.forkserver to run at all); the sweep's own process and
# anything else importing this module do nothing.
if "multiprocessing.forkserver" in sys.modules and enabled():
    warm()
