"""One seed per run, split into independent streams per layer.

``numpy.random.SeedSequence(seed).spawn`` gives each layer its own generator, so
changing the radio model does not reshuffle the demand: runs that differ in
one layer face the same vehicles (common random numbers).
"""

from __future__ import annotations

import attrs
import numpy as np

from .errors import ConfigError

#: Order of the spawned children; append only, never reorder (it would change
#: every published result).
STREAMS = ("demand", "traffic", "comm", "control", "app", "faults", "priority", "security")


@attrs.frozen
class Streams:
    """Independent generators of one run, one per layer."""

    seed: int
    demand: np.random.Generator
    traffic: np.random.Generator
    comm: np.random.Generator
    control: np.random.Generator
    app: np.random.Generator  # the V2I application's timers (report phases)
    faults: np.random.Generator  # injected faults (malformed messages; v2i.faults)
    priority: np.random.Generator  # the election's priority-clock offsets (priority_clock="offset")
    security: np.random.Generator  # who attacks, their keys and targets (v2i.security)

    @classmethod
    def from_seed(cls, seed: int) -> Streams:
        """The run's independent streams, spawned from ``numpy.random.SeedSequence(seed)`` (``seed`` an integer >= 0)."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ConfigError(f"seed must be an integer >= 0, got {seed!r}")
        children = np.random.SeedSequence(int(seed)).spawn(len(STREAMS))
        return cls(int(seed), *(np.random.default_rng(c) for c in children))

    def sumo_seed(self) -> int:
        """A seed for SUMO's own generator, derived from the traffic stream's entropy."""
        return int(np.random.SeedSequence(self.seed).spawn(len(STREAMS))[1].generate_state(1)[0] % (2**31 - 1))
