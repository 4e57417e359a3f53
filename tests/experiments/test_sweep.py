"""Sweeps: identical rows on every executor, resume without loss or duplicates, failures and killed processes."""

from __future__ import annotations

import concurrent.futures as cf
import functools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import attrs
import pytest
import sweep_runners
from sweep_runners import canonical_rows

from v2i.experiments import Store, run_sweep
from v2i.experiments.progress import Progress


def test_sequential_and_pool_give_identical_rows(tmp_path, tiny_experiment):
    seq = run_sweep(tiny_experiment, tmp_path / "seq.sqlite", executor="sequential", progress=False)
    pool = run_sweep(tiny_experiment, tmp_path / "pool.sqlite", workers=2, progress=False)
    assert (seq.done, seq.failed, pool.done, pool.failed) == (4, 0, 4, 0)
    with Store(tmp_path / "seq.sqlite") as a, Store(tmp_path / "pool.sqlite") as b:
        rows = canonical_rows(a)
        assert rows == canonical_rows(b)
    # the rows are real runs: vehicles entered, and equipped vehicles made the RSU receive data
    assert all(r[6]["inserted"] > 0 for r in rows)
    assert any(r[6]["rsu_throughput_bps"] for r in rows if r[4]["penetration"] == 0.5)


def test_any_concurrent_futures_executor(tmp_path, tiny_experiment):
    with cf.ThreadPoolExecutor(max_workers=2) as ex:
        rep = run_sweep(tiny_experiment, tmp_path / "t.sqlite", executor=ex, progress=False)
    assert rep.done == 4 and rep.executor["executor"].endswith("ThreadPoolExecutor")
    run_sweep(tiny_experiment, tmp_path / "seq.sqlite", executor="sequential", progress=False)
    with Store(tmp_path / "t.sqlite") as a, Store(tmp_path / "seq.sqlite") as b:
        assert canonical_rows(a) == canonical_rows(b)


def test_rerun_runs_only_the_missing_runs(tmp_path, tiny_experiment):
    path = tmp_path / "s.sqlite"
    one_seed = attrs.evolve(tiny_experiment, seeds=1)
    first = run_sweep(one_seed, path, executor="sequential", progress=False)
    assert (first.total, first.skipped, first.done) == (2, 0, 2)
    with Store(path) as s:
        before = {(r["config_key"], r["seed"]): r["finished_at"] for r in s.rows()}
    second = run_sweep(tiny_experiment, path, executor="sequential", progress=False)
    assert (second.total, second.skipped, second.done) == (4, 2, 2)
    third = run_sweep(tiny_experiment, path, executor="sequential", progress=False)
    assert (third.skipped, third.done, third.failed) == (4, 0, 0)
    with Store(path) as s:
        rows = list(s.rows())
    assert len(rows) == 4
    kept = [r for r in rows if (r["config_key"], r["seed"]) in before]
    assert len(kept) == 2 and all(r["finished_at"] == before[(r["config_key"], r["seed"])] for r in kept)


def test_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path, tiny_experiment):
    runner = functools.partial(sweep_runners.fail_at, penetration=0.5)
    rep = run_sweep(tiny_experiment, tmp_path / "f.sqlite", runner=runner, workers=2, progress=False)
    assert (rep.done, rep.failed) == (2, 2)
    assert "injected failure at penetration 0.5" in rep.summary()
    with Store(tmp_path / "f.sqlite") as s:
        failed = [r for r in s.rows() if r["status"] == "failed"]
    assert len(failed) == 2 and all("RuntimeError: injected failure" in r["error"] for r in failed)
    # a rerun retries the failed runs (here with the real runner) and keeps the done ones
    again = run_sweep(tiny_experiment, tmp_path / "f.sqlite", executor="sequential", progress=False)
    assert (again.skipped, again.done, again.failed) == (2, 2, 0)


def test_worker_killed_mid_run_is_resubmitted(tmp_path, tiny_experiment):
    marker = tmp_path / "killed"
    runner = functools.partial(sweep_runners.kill_once, marker=str(marker), seed=1, penetration=0.5)
    rep = run_sweep(tiny_experiment, tmp_path / "k.sqlite", runner=runner, workers=2, progress=False)
    assert marker.exists()  # a worker really died of SIGKILL
    assert (rep.done, rep.failed) == (4, 0)
    with Store(tmp_path / "k.sqlite") as s:
        rows = list(s.rows())
    assert len(rows) == 4 and len({(r["config_key"], r["seed"]) for r in rows}) == 4
    killed = [r for r in rows if r["seed"] == 1 and r["config"]["penetration"] == 0.5]
    assert killed[0]["attempts"] == 2
    run_sweep(tiny_experiment, tmp_path / "ref.sqlite", executor="sequential", progress=False)
    with Store(tmp_path / "k.sqlite") as a, Store(tmp_path / "ref.sqlite") as b:
        assert canonical_rows(a) == canonical_rows(b)


def test_run_whose_worker_always_dies_is_failed_and_only_it(tmp_path, tiny_experiment):
    runner = functools.partial(sweep_runners.always_killed, penetration=0.5)
    rep = run_sweep(tiny_experiment, tmp_path / "d.sqlite", runner=runner, workers=2, progress=False, max_attempts=2)
    # the two runs at penetration 0.5 kill every worker they get; the two others share those
    # broken pools but are rerun alone and complete
    assert (rep.done, rep.failed) == (2, 2)
    assert {c.penetration for c, _ in rep.failures} == {0.5}
    assert all("worker process died 2 times running this configuration alone" in e for _, e in rep.failures)


def test_sigkill_of_the_sweep_then_rerun_completes_every_run_once(tmp_path):
    store = tmp_path / "killed.sqlite"
    args = [
        sys.executable,
        "-m",
        "v2i.cli",
        "sweep",
        "--duration",
        "60",
        "--grid",
        "penetration=0,0.5",
        "--grid",
        "demand=300,600,900",
        "--seeds",
        "3",
        "--workers",
        "2",
        "--store",
        str(store),
    ]
    env = dict(os.environ, CI="true")  # plain progress lines, one per tenth of the sweep
    proc = subprocess.Popen(args, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env, cwd=tmp_path)
    total = 2 * 3 * 3
    for line in proc.stderr:  # blocks until the sweep reports progress: no sleep, no polling
        if line.startswith("sweep: ") and "/" in line:
            break
    proc.send_signal(signal.SIGKILL)
    proc.wait(60)
    assert proc.returncode == -signal.SIGKILL
    with Store(store) as s:
        done_before = s.count("done")
        assert s.count() == done_before  # only whole, finished rows
    assert 0 < done_before < total
    rerun = subprocess.run(args, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{done_before} already in the store" in rerun.stderr
    with Store(store) as s:
        rows = list(s.rows())
    keys = [(r["config_key"], r["seed"]) for r in rows]
    assert len(keys) == total and len(set(keys)) == total
    assert all(r["status"] == "done" for r in rows)


def _pool_processes(sweep_pid: int) -> list[int]:
    """Live processes started for the sweep ``sweep_pid`` (they carry its pid in their environment)."""
    from v2i.experiments.orphans import SWEEP_PID_ENV

    mark = f"{SWEEP_PID_ENV}={sweep_pid}".encode()
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/environ", "rb") as f:
                env = f.read().split(b"\0")
            with open(f"/proc/{entry}/stat") as f:
                state = f.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if mark in env and state != "Z":
            found.append(int(entry))
    return found


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads the process table from /proc")
def test_sigkill_of_the_sweep_leaves_no_process_behind(tmp_path):
    # Killed while its fork server starts and forks the first workers: the
    # moment that used to leave the server and a worker waiting forever.
    args = [
        sys.executable,
        "-m",
        "v2i.cli",
        "sweep",
        "--duration",
        "60",
        "--grid",
        "demand=300,600,900",
        "--seeds",
        "4",
        "--workers",
        "2",
        "--store",
        str(tmp_path / "orphans.sqlite"),
    ]
    proc = subprocess.Popen(
        args, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL, env=dict(os.environ, CI="true"), cwd=tmp_path
    )
    deadline = time.monotonic() + 120
    while not _pool_processes(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before its pool started"
    proc.send_signal(signal.SIGKILL)
    proc.wait(60)
    deadline = time.monotonic() + 30  # workers check on the sweep every orphans.POLL_INTERVAL
    while (left := _pool_processes(proc.pid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    for p in left:  # do not leave them to the next test either
        os.kill(p, signal.SIGKILL)
    assert left == []


def test_progress_reports_every_run(tmp_path, tiny_experiment):
    import io

    out = io.StringIO()
    bar = Progress(stream=out, interactive=False)
    run_sweep(tiny_experiment, tmp_path / "p.sqlite", executor="sequential", progress=bar)
    text = out.getvalue()
    assert "sweep: 4 runs" in text
    assert "4/4" in text and "sweep finished" in text and "4 done" in text


def test_bad_store_fails_before_any_run(tmp_path, tiny_experiment):
    junk = Path(tmp_path / "junk.sqlite")
    junk.write_bytes(b"not a database" * 200)
    from v2i.experiments.store import IncompatibleStore

    marker = tmp_path / "ran"
    runner = functools.partial(sweep_runners.kill_once, marker=str(marker), seed=0, penetration=0.0)
    with pytest.raises(IncompatibleStore):
        run_sweep(tiny_experiment, junk, runner=runner, executor="sequential", progress=False)
    assert not marker.exists()


def test_provenance_names_what_the_last_bits_depend_on(monkeypatch):
    from v2i.experiments import sweep

    assert sweep.numpy_simd()  # the targets numpy dispatches to, "baseline" or "?"
    lib = sweep.blas_library()
    assert lib == "?" or lib.split()[0] in {"openblas", "mkl", "blis", "accelerate", "flexiblas"}
    import scipy.linalg  # noqa: F401  (scipy's own BLAS loaded too: numpy's is the one named)
    from threadpoolctl import threadpool_info

    numpy_blas = [x for x in threadpool_info() if x["user_api"] == "blas" and "numpy" in x["filepath"]]
    if numpy_blas:
        assert sweep.blas_library().split()[1] == str(numpy_blas[0]["version"])
    # numpy versions without the names np.show_runtime reads: said, not guessed
    import builtins

    real_import = builtins.__import__

    def no_cpu_names(name, *args, **kwargs):
        if name == "numpy._core._multiarray_umath":
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_cpu_names)
    assert sweep.numpy_simd() == "?"
