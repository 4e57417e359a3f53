"""
Your own controller, your own backend, your own protocol
========================================================

Every layer of v2i is a :class:`typing.Protocol`: a class that has the
methods of the interface is a part, with no base class to inherit. A part is
used by passing the class itself, or by name once it is in the layer's
registry (:mod:`v2i.registry`); a package of your own adds names to the
registries through the entry-point group ``v2i.plugins``, so that ``v2i
run``, the sweeps and ``Simulation`` all find them. This page writes one
part per layer, runs each, and packages them as a plug-in.
"""

# %%
# The interfaces
# --------------
#
# One Protocol per layer, each in its layer's ``base.py``. The methods and
# their first docstring lines are read from the code here:
import inspect

from v2i.comm.base import CommBackend
from v2i.control.base import Controller
from v2i.protocols.base import V2IProtocol
from v2i.traffic.base import TrafficBackend

for proto in (TrafficBackend, CommBackend, V2IProtocol, Controller):
    print(f"{proto.__module__}.{proto.__name__}: {inspect.getdoc(proto).splitlines()[0]}")
    for name, fn in vars(proto).items():
        if inspect.isfunction(fn) and not name.startswith("_"):
            print(f"    {name}{inspect.signature(fn)}")
            print(f"        {inspect.getdoc(fn).splitlines()[0]}")
    print()

# %%
# A controller
# ------------
#
# A controller is built once per junction as ``cls(junction, params,
# **options)`` and declares ``interval`` (s between two calls of ``decide``),
# ``timing`` (the rules the signal head enforces, whatever ``decide`` asks),
# ``sources`` (the information it can read) and ``default_source``. This one
# serves the phase whose queue is longest, but only when it beats the green
# phase's queue by ``margin`` vehicles: a hysteresis that keeps it from
# switching for one vehicle. The view carries per-approach queues on every
# source (:doc:`/controllers`).
import numpy as np

from v2i.control.base import Decision, approach_phases, green_timing


class QueueMargin:
    """Serve the longest queue when it beats the green phase's by ``margin`` vehicles."""

    sources = frozenset({"detectors", "perfect", "v2i"})
    default_source = "detectors"
    interval = 1.0  # s

    def __init__(self, junction, params, margin: float = 3.0, min_green: float = 10.0):
        self.timing = green_timing(junction, min_green, 60.0, params.yellow_duration)  # s
        self.phase_of = approach_phases(junction)
        self.margin = margin

    def decide(self, view, t):
        """The phase of the longest queue, if it beats the green one's by ``margin``; else None."""
        queue = np.bincount(self.phase_of, weights=view.queue, minlength=len(view.junction.phases))
        best = int(np.argmax(queue))
        if view.in_clearance or best == view.phase or queue[best] < queue[view.phase] + self.margin:
            return None
        return Decision(phase=best)


import v2i

scenario = v2i.scenarios.single_junction(demand=600, penetration=0.5, duration=180.0)
for controller in (QueueMargin, "fixed"):
    r = v2i.Simulation(scenario, controller=controller, seed=1).run()
    name = getattr(controller, "__name__", controller)
    print(f"{name:<12} mean travel time {r.mean_travel_time:5.1f} s, action interval {r.mean_action_interval:5.1f} s")

# %%
# A comm backend
# --------------
#
# A comm backend models the channel and the network stack. Starting from an
# existing one is the short way: this is the ideal channel (no delay, no
# loss within its range) with one change, each UDP reception (a beacon heard
# by one node) lost with probability ``loss``, drawn from the comm stream the
# backend receives in ``attach`` so that a seed gives the same losses in any
# process. TCP stays reliable, as it is on the ideal channel.
from v2i.comm.base import Delivered
from v2i.comm.ideal import LINK_BUDGET, IdealComm
from v2i import validate


class LossyIdeal(IdealComm):
    """The ideal channel, with each UDP reception lost with probability ``loss``."""

    name = "lossy"
    capabilities = frozenset({"range", "loss"})

    def __init__(self, loss: float = 0.2, range_m: float | str | None = LINK_BUDGET):
        super().__init__(range_m=range_m)
        validate.check("loss", loss, validate.probability)  # ConfigError naming it outside [0, 1]
        self.loss = float(loss)

    def attach(self, rsu_ids, rsu_xy, params=None, rng=None):
        """Start fresh (as the ideal channel) and keep the comm stream for the losses."""
        super().attach(rsu_ids, rsu_xy, params, rng)
        self.rng = rng if rng is not None else np.random.default_rng(0)

    def advance(self, until):
        """The ideal channel's deliveries by ``until`` (s), less the lost UDP receptions."""
        d = super().advance(until)
        udp = np.flatnonzero(d.messages["conn"] < 0)
        lost = udp[self.rng.random(udp.size) < self.loss]
        if lost.size == 0:
            return d
        self._stats.udp_received -= lost.size
        self._stats.dropped += lost.size
        return Delivered(np.delete(d.messages, lost), d.events)


# %%
# The conformance kit runs the CommBackend contract on it, as the test suite
# does on every built-in backend (:mod:`v2i.testing`): a scripted exchange
# of beacons, a TCP connection, bad input, a node leaving; it raises
# ``ContractViolation`` naming the broken rule.
from v2i.testing import check_comm_backend

check_comm_backend(lambda: LossyIdeal(loss=0.3))
print("LossyIdeal passes check_comm_backend")

# %%
# A protocol
# ----------
#
# The application protocol runs the OBUs and the RSUs. This one is the
# paper's protocol with one addition: it counts the "elected" messages its
# RSUs send, per junction. What ``stats`` returns is recorded in the result
# as ``protocol_extra``.
from v2i.protocols import PaperProtocol


class CountingPaper(PaperProtocol):
    """The paper's protocol, counting the "elected" messages per junction."""

    name = "paper-counted"

    def attach(self, network, *args, **kwargs):
        """Start fresh (as the paper's protocol), with a zero count per junction."""
        super().attach(network, *args, **kwargs)
        self.junction_ids = [j.id for j in network.junctions]
        self.elected_sent = np.zeros(len(network.junctions), np.int64)

    def elected(self, comm, junctions, vehicles, t):
        """Send the "elected" messages, and count them."""
        np.add.at(self.elected_sent, np.asarray(junctions, np.int64), 1)
        super().elected(comm, junctions, vehicles, t)

    def stats(self):
        """ "elected" messages sent, per junction id."""
        return {"elected_sent": dict(zip(self.junction_ids, self.elected_sent.tolist()))}


# %%
# The registry
# ------------
#
# Each layer's registry maps names to parts; :func:`v2i.registry.registry`
# returns the registry of an axis. Registering makes a part usable by name in
# a :class:`~v2i.RunConfig`, in ``Simulation`` and in sweeps run in this
# process, with the same checks as the built-in names (a misspelt name is
# refused with the closest one).
from v2i.errors import UnknownBackend
from v2i.registry import HOMES, registry

print("axes:", ", ".join(HOMES))
registry("controllers").register("queue-margin", QueueMargin)
registry("comm").register("lossy", LossyIdeal)
registry("protocols").register("paper-counted", CountingPaper)
print("comm backends:", ", ".join(registry("comm").names()))
try:
    v2i.run_config(v2i.RunConfig(scenario="single-junction", comm="lossyy", duration=30.0))
except UnknownBackend as e:
    print("error:", e)

# %%
# All three together, and the loss as a parameter (``--param comm.loss=0.6``
# on the command line):
import attrs

base = v2i.RunConfig(
    scenario="single-junction",
    demand=600.0,
    penetration=0.8,
    duration=180.0,
    controller="election",
    comm="lossy",
    protocol="paper-counted",
    seed=1,
)
for loss in (0.0, 0.3, 0.6):
    r = v2i.run_config(attrs.evolve(base, params={"comm.loss": loss}))
    print(
        f"loss {loss:.1f}: {r.messages_delivered:5d} messages delivered, "
        f"action interval {r.mean_action_interval:5.1f} s, elected {r.protocol_extra['elected_sent']}"
    )

# %%
# The RSU elects about as often whatever the loss (the counts), but the
# light changes less often. A lost beacon delays a vehicle's connection to
# its RSU (a vehicle connects when it hears one), so an approaching vehicle
# enters the map later; the position reports themselves go over TCP, which
# this loss does not touch.
#
# A plug-in package
# -----------------
#
# A registration in a script lives in that script's process. A package makes
# its parts known to every process (the ``v2i`` command, each worker of a
# sweep) by declaring a function in the entry-point group ``v2i.plugins``:
#
# .. code-block:: toml
#
#     # pyproject.toml of the package "v2i-queue-margin"
#     [project.entry-points."v2i.plugins"]
#     queue-margin = "v2i_queue_margin:register"
#
# .. code-block:: python
#
#     # v2i_queue_margin/__init__.py
#     def register(registries):
#         registries.controllers["queue-margin"] = QueueMargin
#         registries.comm["lossy"] = LossyIdeal
#         registries.protocols["paper-counted"] = CountingPaper
#
# v2i loads every entry point of the group once, the first time any
# registry is asked for a name; a plug-in that fails to load raises
# :class:`~v2i.registry.PluginError` naming it. Below, a package is installed
# the way pip leaves one on ``sys.path`` (a module and its ``.dist-info``
# folder with ``entry_points.txt``), and ``v2i run`` finds its controller
# by name in a process of its own.
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

from v2i.registry import GROUP

site = Path(tempfile.mkdtemp())
(site / "v2i_queue_margin.py").write_text(
    textwrap.dedent('''
    """A v2i plug-in: the fixed program at half its state durations, as controller "half-cycle"."""
    import attrs

    from v2i.control.fixed import FixedCycle


    class HalfCycle(FixedCycle):
        def __init__(self, junction, params=None):
            super().__init__(junction, params)
            self.timing = attrs.evolve(
                self.timing,
                max_state=tuple(m / 2 for m in self.timing.max_state),
                min_state=self.timing.min_state / 2,
            )


    def register(registries):
        registries.controllers["half-cycle"] = HalfCycle
    ''')
)
dist = site / "v2i_queue_margin-0.1.dist-info"
dist.mkdir()
(dist / "METADATA").write_text("Metadata-Version: 2.1\nName: v2i-queue-margin\nVersion: 0.1\n")
(dist / "entry_points.txt").write_text(f"[{GROUP}]\nhalf-cycle = v2i_queue_margin:register\n")
print((dist / "entry_points.txt").read_text())

env = dict(os.environ, PYTHONPATH=str(site) + os.pathsep + os.environ.get("PYTHONPATH", ""))
cmd = ["run", "--controller", "half-cycle", "--penetration", "0", "--duration", "180", "--json"]
proc = subprocess.run([sys.executable, "-m", "v2i.cli", *cmd], capture_output=True, text=True, env=env, check=True)
result = json.loads(proc.stdout)
print("$ v2i", " ".join(cmd))
print(
    f"controller {result['controller']}: mean action interval {result['mean_action_interval']} s (the program's: 45 s)"
)

# %%
# This page's registrations are removed again, so that the pages built after
# it see the built-in names only.
registry("controllers").pop("queue-margin")
registry("comm").pop("lossy")
registry("protocols").pop("paper-counted")
