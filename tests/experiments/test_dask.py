"""Dask distributed: identical rows to a sequential sweep, and a worker lost mid-run is retried."""

from __future__ import annotations

import functools

import pytest
import sweep_runners
from sweep_runners import canonical_rows

from v2i.experiments import DaskExecutor, Store, run_sweep

pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def dask_local():
    """One LocalCluster (2 single-threaded worker processes) shared by the module's tests."""
    ex = DaskExecutor("local", workers=2)
    yield ex
    ex.close()


def test_dask_rows_equal_sequential_rows(tmp_path, tiny_experiment, dask_local):
    rep = run_sweep(tiny_experiment, tmp_path / "dask.sqlite", executor=dask_local, progress=False)
    assert (rep.done, rep.failed) == (4, 0) and rep.executor["executor"] == "dask"
    run_sweep(tiny_experiment, tmp_path / "seq.sqlite", executor="sequential", progress=False)
    with Store(tmp_path / "dask.sqlite") as a, Store(tmp_path / "seq.sqlite") as b:
        assert canonical_rows(a) == canonical_rows(b)


def test_lost_dask_worker_is_retried(tmp_path, tiny_experiment, dask_local):
    marker = tmp_path / "killed"
    runner = functools.partial(sweep_runners.kill_once, marker=str(marker), seed=0, penetration=0.5)
    rep = run_sweep(tiny_experiment, tmp_path / "lost.sqlite", executor=dask_local, runner=runner, progress=False)
    assert marker.exists()  # the worker process running that task died of SIGKILL
    assert (rep.done, rep.failed) == (4, 0)  # the scheduler rescheduled it on a live worker
    with Store(tmp_path / "lost.sqlite") as s:
        rows = list(s.rows())
        assert len({(r["config_key"], r["seed"]) for r in rows}) == 4
        killed_pid = sweep_runners.marker_pid(str(marker))
        assert all(r["status"] == "done" for r in rows)
    # the nanny replaced the dead worker: the cluster is whole again
    pids = dask_local.client.run(lambda: __import__("os").getpid())
    assert killed_pid not in pids.values()


def test_local_dask_through_run_sweep_argument(tmp_path, tiny_experiment):
    rep = run_sweep(tiny_experiment, tmp_path / "d.sqlite", dask="local", workers=1, progress=False)
    assert rep.done == 4 and rep.executor["workers"] == 1
