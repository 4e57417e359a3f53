"""
Sweeps, the result store and pandas
===================================

An :class:`~v2i.experiments.Experiment` is a base run, a grid of values and a
list of seeds; :func:`~v2i.experiments.run_sweep` runs every missing
(configuration, seed) pair on the local cores or on a Dask cluster and records
each in a SQLite :class:`~v2i.experiments.Store`, one row per run with every
indicator and its provenance. Same seed, same inputs: the same numbers on any
executor. This page runs a small sweep on the local cores, in one process and
on a Dask cluster of two workers, resumes it, and reads the store with pandas
(:doc:`/experiments` has the whole story).
"""

# %%
# The experiment
# --------------
#
# The single junction for 120 s, fixed cycle and election, three penetration
# rates, three seeds: 18 runs.
import tempfile
from pathlib import Path

from v2i.config import RunConfig
from v2i.experiments import Experiment, Store, run_sweep

exp = Experiment(
    name="tutorial",
    base=RunConfig(scenario="single-junction", demand=500.0, duration=120.0),
    grid={"penetration": [0.2, 0.5, 1.0]},
    controllers=["fixed", "election"],
    seeds=3,
)
workdir = Path(tempfile.mkdtemp())

# %%
# On every local core, then in one process
# ----------------------------------------
#
# ``workers=None`` takes every core; ``executor="sequential"`` runs in this
# process (handy in a debugger).
pool = run_sweep(exp, workdir / "pool.sqlite", progress=False)
print(f"pool: {pool.done} runs done, {pool.failed} failed")
seq = run_sweep(exp, workdir / "sequential.sqlite", executor="sequential", progress=False)
print(f"sequential: {seq.done} runs done, {seq.failed} failed")

INDICATORS = ["mean_travel_time", "mean_action_interval", "ended", "messages_sent"]


def indicators(path):
    """The stored indicators, one row per (controller, penetration, seed), in a fixed order."""
    with Store(path) as store:
        frame = store.to_frame(status="done")
    return frame.sort_values(["controller", "penetration", "seed"])[
        ["controller", "penetration", "seed", *INDICATORS]
    ].reset_index(drop=True)


a, b = indicators(workdir / "pool.sqlite"), indicators(workdir / "sequential.sqlite")
print("identical on both executors:", a.equals(b))

# %%
# On a Dask cluster
# -----------------
#
# ``dask="tcp://host:8786"`` sends the runs to a running Dask scheduler, so a
# sweep spreads over as many machines as the cluster has (each worker needs
# v2i installed; the store stays with the caller, which writes each result as
# it comes back). Here the cluster is a ``LocalCluster`` of two worker
# processes, one thread each, started for the purpose; ``dask="local"`` would
# start one itself (``workers=`` processes). The dashboard of a real cluster
# shows the runs as tasks.
from distributed import LocalCluster

with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
    on_dask = run_sweep(exp, workdir / "dask.sqlite", dask=cluster.scheduler_address, progress=False)
print(f"dask: {on_dask.done} runs done, {on_dask.failed} failed")
print("identical on Dask:", indicators(workdir / "dask.sqlite").equals(a))
print("executor:", {k: v for k, v in on_dask.executor.items() if k in ("executor", "workers", "threads")})

# %%
# Resuming
# --------
#
# A sweep skips what the store already holds, so a killed sweep resumes where
# it stopped, and a grid extended later runs only its new points.
again = run_sweep(exp, workdir / "pool.sqlite", progress=False)
print(f"second call: {again.done} run, {again.skipped} already in the store")

# %%
# The store as a DataFrame
# ------------------------
#
# :meth:`~v2i.experiments.Store.to_frame` gives one row per run (pandas is the
# ``pandas`` extra). The seeds are paired: the same seed gives the same
# vehicles to both controllers, so the per-seed difference is a sharp
# comparison.
frame = a
summary = frame.groupby(["controller", "penetration"])["mean_travel_time"].agg(["mean", "std", "count"])
print(summary.round(2))
wide = frame.pivot_table(index=["penetration", "seed"], columns="controller", values="mean_travel_time")
wide["election - fixed"] = wide["election"] - wide["fixed"]
wide.round(2)

# %%
# A figure from the store
# -----------------------
import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(6, 3.2), layout="constrained")
for controller, group in frame.groupby("controller"):
    stats = group.groupby("penetration")["mean_travel_time"].agg(["mean", "std"])
    ax.errorbar(stats.index, stats["mean"], yerr=stats["std"], marker="o", capsize=3, label=controller)
ax.set_xlabel("penetration rate")
ax.set_ylabel("mean travel time (s)")
ax.set_title("Single junction, 120 s, 3 seeds (mean and standard deviation)")
ax.legend()
plt.show()
