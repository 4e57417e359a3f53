"""The local pool's fork server warms itself: each fresh worker starts with numba and the kernels loaded."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import sweep_runners

from v2i.experiments import warm as warm_module
from v2i.experiments.executors import PRELOAD


def test_warm_is_the_last_module_the_fork_server_preloads():
    assert PRELOAD[-1] == "v2i.experiments.warm"


def test_warm_up_loads_numba_and_the_kernels():
    assert warm_module.warm() is True
    loaded, kernels = sweep_runners.kernels_loaded()
    assert loaded and kernels > 0


def test_importing_it_elsewhere_does_nothing():
    # only a fork server warms itself on import: a program importing v2i does not load numba
    code = "import sys, v2i.experiments.warm; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_a_failed_warm_up_warns_and_is_skipped(monkeypatch):
    monkeypatch.setattr(warm_module, "WARM_RUNS", (dict(scenario="no-such-scenario"),))
    with pytest.warns(RuntimeWarning, match="warm-up was skipped"):
        assert warm_module.warm() is False


_PROBE = """
import sweep_runners
from v2i.experiments.executors import LocalPool
pool = LocalPool(workers=1)
try:
    print(*pool.submit(sweep_runners.kernels_loaded, None).result(timeout=300))
finally:
    pool.close()
"""


@pytest.mark.parametrize(
    ("value", "on"), [(None, True), ("1", True), ("0", False), ("False", False), (" off ", False), ("no", False)]
)
def test_the_environment_variable_turns_it_off(monkeypatch, value, on):
    if value is None:
        monkeypatch.delenv(warm_module.WARM_ENV, raising=False)
    else:
        monkeypatch.setenv(warm_module.WARM_ENV, value)
    assert warm_module.enabled() is on


@pytest.mark.skipif(sys.platform != "linux", reason="the fork server is Linux's start method here")
@pytest.mark.parametrize(("env", "expected"), [("1", True), ("0", False)])
def test_pool_workers_start_warm_unless_told_not_to(env, expected):
    # a fresh interpreter each time: the fork server is started once per process and then reused
    here = Path(sweep_runners.__file__).parent
    environ = {**os.environ, warm_module.WARM_ENV: env, "PYTHONPATH": str(here)}
    out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, check=True, env=environ)
    loaded, kernels = out.stdout.split()
    assert loaded == str(expected)
    assert (int(kernels) > 0) is expected
