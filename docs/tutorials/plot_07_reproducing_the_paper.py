"""
Reproducing the paper
=====================

``v2i reproduce`` runs one of the paper's two experiments (:doc:`/scenarios`)
into a folder: every run in a resumable SQLite store, the paper-format tables
in Markdown, LaTeX and CSV, the figures, and a manifest of what ran. This page
runs the single junction's experiment in its quick form, looks at the
surfaces, reads the tables, and recomputes one cell's paired statistics by
hand to show what the numbers mean.

The full experiments are the same commands without ``--quick``:

.. code-block:: sh

    v2i reproduce junction            # 12 demands x 11 penetrations x 3 seeds, 600 s each
    v2i reproduce grid                # 10 configurations x 20 seeds, 1800 s each

Both default to SUMO and the statistical radio model, as in the paper; a
killed run resumes where it stopped when the same command is given again.
"""

# %%
# One command
# -----------
#
# ``--quick`` keeps the layout of the experiment but shrinks it: two demands
# (300 and 900 veh/h per lane) x three penetration rates (0, 50 and 100 %),
# 120 s each. Three seeds instead of the quick form's one, so that the paired
# statistics below have something to pair. The command is run here exactly as
# in a shell.
import subprocess
import sys
import tempfile
from pathlib import Path

out = Path(tempfile.mkdtemp()) / "reproduce-junction"
cmd = ["v2i", "reproduce", "junction", "--quick", "--seeds", "3", "--out", str(out), "--quiet"]
print("$", " ".join(cmd[:-3]), "--out reproduce-junction --quiet")
proc = subprocess.run([sys.executable, "-m", "v2i.cli", *cmd[1:]], capture_output=True, text=True, check=True)
print(proc.stdout.strip().splitlines()[-1])

# %%
# What the folder holds
# ---------------------
#
# ``results.sqlite`` is the store (one row per run, every indicator of
# :doc:`/indicators`); ``tables.*`` are the tables; ``figures/`` the
# surfaces and heat maps, in PNG and PDF; ``manifest.json`` says what ran,
# with which versions, and the SHA-256 of every file, so that a reproduction
# can be checked later.
import json

for path in sorted(out.rglob("*")):
    if path.is_file() and (path.parent == out or path.suffix == ".png"):
        print(f"{path.relative_to(out)!s:<55} {path.stat().st_size:>8} bytes")
manifest = json.loads((out / "manifest.json").read_text())
print()
print("runs:", manifest["runs"])
print("executor:", manifest["executor"])
print("versions:", {k: v for k, v in manifest["provenance"].items() if k in ("v2i", "python", "numpy", "sumo")})

# %%
# Reading the surfaces
# --------------------
#
# Each one-junction indicator is drawn over the demand x penetration plane,
# as a 3D surface and as a heat map of the mean over the seeds. Two of the
# six are shown here. The mean action interval (time between two green
# onsets of a new state) is 45 s without equipped vehicles: nobody is
# elected, and the light runs the open-loop program to its maximum state
# duration. With equipped vehicles at a light demand, a challenger near the
# light often finds the priority approach empty or far, is elected, and cuts
# the state short. At a high demand both approaches queue: the priority
# approach's lead is always close, it wins every election (Algorithm 1,
# :doc:`/model`), and since the priority passes to the other approach every
# half cycle, the light is back at 45 s. The RSU throughput grows with both
# the demand and the penetration: it is the position reports of the
# equipped vehicles in range.
import matplotlib.image as mpimg
import matplotlib.pyplot as plt

fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained")
for ax, name in zip(axes, ["mean_action_interval_heatmap", "rsu_throughput_bps_surface"]):
    ax.imshow(mpimg.imread(out / "figures" / f"junction_{name}.png"))
    ax.set_axis_off()
plt.show()

# %%
# Reading the tables
# ------------------
#
# ``tables.md`` holds one table per indicator, rows = demand, columns =
# penetration. A cell is the mean ± standard deviation over the seeds; in
# brackets, the per-seed change (%) against the baseline column, penetration
# 0 % (the same demand and the same seed without any equipped vehicle), as
# mean ± std. Below each table, the 95 % confidence interval of that change
# and the p-value of a paired test. Here is the mean action interval's:
text = (out / "tables.md").read_text()
start = text.index("**Mean action interval (s)**")
print(text[start:])

# %%
# The same tables come back from the store at any time, with another test
# or other axes, through ``v2i results``:
res = subprocess.run(
    [sys.executable, "-m", "v2i.cli", "results", str(out / "results.sqlite"), "--paper"]
    + ["--rows", "demand", "--cols", "penetration", "--indicators", "ended_ratio", "--test", "t"],
    capture_output=True,
    text=True,
    check=True,
)
print("$ v2i results reproduce-junction/results.sqlite --paper --rows demand --cols penetration \\")
print("      --indicators ended_ratio --test t")
print(res.stdout)

# %%
# Paired statistics, by hand
# --------------------------
#
# Why paired: one seed gives the same vehicles at every penetration rate, and
# its equipped fleet at a lower rate is a subset of the one at a higher rate
# (a vehicle is equipped when its own uniform draw is below the rate,
# :doc:`/model`). The difference between two cells of the same seed is then
# the effect of the change without the luck of the draw, and its spread over
# the seeds can be much smaller than either cell's. The table's bracket is
# the mean of the per-seed relative changes, not the change of the means.
# Recomputed from the store for one cell, demand 300 veh/h per lane,
# penetration 50 %:
import numpy as np
from scipy import stats

from v2i.experiments import Store, paired_table

with Store(out / "results.sqlite") as store:
    frame = store.to_frame(status="done")
    records = store.records(status="done")
cell = frame[frame.demand == 300.0].pivot_table(index="seed", columns="penetration", values="mean_action_interval")
x, base = cell[0.5].to_numpy(), cell[0.0].to_numpy()
change = 100.0 * (x - base) / base
half = stats.t.ppf(0.975, change.size - 1) * change.std(ddof=1) / np.sqrt(change.size)
print(cell.round(2))
print(f"per-seed change (%): {np.round(change, 2)}")
print(f"mean {change.mean():.2f} %, std {change.std(ddof=1):.2f} %")
print(f"95 % CI [{change.mean() - half:.2f}, {change.mean() + half:.2f}] %")
print(f"Wilcoxon signed-rank p = {stats.wilcoxon(x, base).pvalue:.3f}")

table = paired_table(records, "mean_action_interval", rows="demand", cols="penetration")
c = table.cell(300.0, 0.5)
print(f"the table's cell: change {c.change_mean:.2f} ± {c.change_std:.2f} %, p = {c.p_value:.3f}")

# %%
# With three seeds the smallest two-sided p-value the Wilcoxon signed-rank
# test can give is 2 / 2³ = 0.25, however large the effect: the quick run
# shows the layout, not evidence. The single junction's demand is inserted at
# constant headways, so its seeds vary only the equipped vehicles and the
# radio, and three seeds per point suffice for its surfaces; the grid's random
# trips need more, hence its 20 seeds (the smallest Wilcoxon p-value 20 seeds
# allow is 2 / 2²⁰, about 2e-6). ``--test t`` uses the paired t-test instead,
# which assumes normal per-seed differences.

# %%
# The radio ladder
# ----------------
#
# A conclusion drawn on one radio model may not hold on another: the ideal
# channel loses nothing within its range, the statistical and event-level
# 802.11p models lose frames to collisions and fading, and the election reads
# what arrives (:doc:`/conclusions`). Given a comma-separated list,
# ``--comm`` runs the same seeds once per radio model, each into its own
# folder, and writes ``ladder.md``: the tables side by side, then every cell
# whose conclusion (the sign of the paired change, or its significance at 5 %)
# differs between the models. ``--traffic ca,sumo`` and ``--variants`` (the
# readings of the algorithm, :doc:`/model`) make the same report across
# traffic backends and readings.
ladder = Path(tempfile.mkdtemp()) / "ladder-junction"
cmd = ["v2i", "reproduce", "junction", "--quick", "--seeds", "3", "--comm", "ideal,statistical"]
print("$", " ".join(cmd), "--out ladder-junction --quiet")
subprocess.run(
    [sys.executable, "-m", "v2i.cli", *cmd[1:], "--out", str(ladder), "--quiet"],
    capture_output=True,
    text=True,
    check=True,
)
print(sorted(p.name for p in ladder.iterdir()))
# One of the report's tables, and its list of the conclusions that change:
report = (ladder / "ladder.md").read_text()
print(report[report.index("**Mean action interval") :])
