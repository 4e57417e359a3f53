"""Information sources: how a junction's :class:`KnownVehicles` are filled.

* ``v2i``: the RSU's dynamic map (only equipped vehicles it heard), built by
  :class:`v2i.apps.intersection.IntersectionApp`.
* ``perfect``: ground truth from the traffic backend: every vehicle on the
  junction's incoming edges (approaching) and outgoing edges (leaving).
* ``none``: nothing (open-loop control).
"""

from __future__ import annotations

import numpy as np

from ..scenario import Network
from ..traffic.base import VehicleStates
from .base import KnownVehicles

SOURCES = ("v2i", "perfect", "none")


class PerfectSource:
    """Ground-truth observations of every junction of a network."""

    def __init__(self, network: Network) -> None:
        self.network = network
        n_edges = len(network.edges)
        self.length = np.array([e.length for e in network.edges])
        # edge index -> (junction index, approach index) for incoming, -1 otherwise
        self.in_junction = np.full(n_edges, -1)
        self.in_approach = np.full(n_edges, -1)
        self.out_junction = np.full(n_edges, -1)
        for k, j in enumerate(network.junctions):
            for a, e in enumerate(j.incoming):
                self.in_junction[network.edge_index[e]] = k
                self.in_approach[network.edge_index[e]] = a
            for e in j.outgoing:
                self.out_junction[network.edge_index[e]] = k

    def known_vehicles(self, junction: int, vs: VehicleStates) -> KnownVehicles:
        inc = self.in_junction[vs.edge] == junction
        out = self.out_junction[vs.edge] == junction
        sel = inc | out
        e = vs.edge[sel]
        return KnownVehicles(
            id=vs.id[sel].astype(np.int64),
            approach=np.where(inc[sel], self.in_approach[e], -1),
            distance=np.where(inc[sel], self.length[e] - vs.pos[sel], vs.pos[sel]),
            approaching=inc[sel],
            speed=vs.speed[sel].astype(float),
            age=np.zeros(int(sel.sum())),
        )
