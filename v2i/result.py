"""The indicators of one run (defined in docs/indicators.md)."""

from __future__ import annotations

import math
from typing import Any

import attrs
import numpy as np

#: Keys of ``v2i run --json`` that every result carries (the CLI contract).
CONTRACT_KEYS = (
    "scenario",
    "traffic",
    "comm",
    "controller",
    "seed",
    "duration",
    "inserted",
    "ended",
    "running",
    "waiting",
    "ended_ratio",
    "mean_travel_time",
    "mean_travel_time_equipped",
    "mean_action_interval",
    "tcp_delay_mean",
    "rsu_throughput_bps",
    "app_data_rate_bps",
    "messages_sent",
    "messages_delivered",
    "wall_time_s",
)


def _opt(x: float | None) -> float | None:
    """None for an indicator that does not apply (nan), a plain float otherwise."""
    if x is None:
        return None
    x = float(x)
    return None if math.isnan(x) else x


@attrs.frozen(kw_only=True)
class Result:
    """Indicators of one run. ``None`` marks an indicator that does not apply.

    Traffic
    -------
    inserted, ended, running, waiting : int
        Vehicles inserted; arrived by the end; in the network at the end;
        due but not yet inserted at the end.
    ended_ratio : float or None
        ended / inserted.
    mean_travel_time, mean_travel_time_equipped, mean_travel_time_unequipped : float or None
        s, arrival - insertion, over ended vehicles (all / equipped / not).
    mean_insertion_delay : float or None
        s, insertion - scheduled departure, over inserted vehicles.
    mean_action_interval : float or None
        s, mean time between two consecutive green onsets of a new state,
        per junction, averaged over junctions (45 s for the open-loop program).
    mean_action_interval_equipped : float or None
        Same, over equipped junctions only.

    Communication
    -------------
    tcp_delay_mean : float or None
        s, sum of TCP application-message delays / messages delivered.
    rsu_throughput_bps : float or None
        bit/s, TCP application payload received by RSUs / simulated time.
    app_data_rate_bps : float or None
        bit/s, TCP application payload sent by vehicles / simulated time.
    messages_sent, messages_delivered : int
        UDP datagrams + TCP messages sent; UDP receptions + TCP deliveries.
    tcp_delivery_ratio : float or None
        TCP messages delivered / sent.
    connections_opened : int
        TCP connections the vehicles opened.

    Protocol
    --------
    protocol : str
        The V2I application protocol (``"paper"``, ``"bsm"``; docs/protocols.md).
    protocol_extra : dict
        The protocol's own counters (``bsm``: BSMs sent, bytes, heard by RSUs,
        their mean delay in s).

    Faults
    ------
    faults : dict
        Counters of the faults of the run (docs/faults.md): with a fault set,
        ``rsu_outage`` / ``radio_blackout`` windows begun and the messages
        they lost (``rsu_outage_lost``, ``radio_blackout_lost``),
        ``disconnect`` (connections broken mid-report),
        ``malformed_injected``, ``fallback`` (junction fallbacks to the
        program) and ``fallback_s`` (s, junction-seconds in fallback); with
        or without, ``malformed_rejected.REASON`` for each reason the RSUs
        rejected a message for (empty: no fault, nothing rejected).

    Settings
    --------
    comm_extra : dict
        Counters of the comm backend (frames, collisions, retries, ...).
    traffic_extra : dict
        Settings of the traffic backend that the run description does not
        show, e.g. SUMO's ``vehicle_type`` (empty for the automaton).
    """

    scenario: str
    traffic: str
    comm: str
    controller: str
    source: str
    seed: int
    duration: float
    penetration: float
    equipped_junctions: int
    junctions: int
    inserted: int
    ended: int
    running: int
    waiting: int
    ended_ratio: float | None
    mean_travel_time: float | None
    mean_travel_time_equipped: float | None
    mean_travel_time_unequipped: float | None
    mean_insertion_delay: float | None
    mean_action_interval: float | None
    mean_action_interval_equipped: float | None
    tcp_delay_mean: float | None
    rsu_throughput_bps: float | None
    app_data_rate_bps: float | None
    messages_sent: int
    messages_delivered: int
    tcp_delivery_ratio: float | None
    connections_opened: int
    connections_established: int
    comm_extra: dict = attrs.field(factory=dict)
    traffic_extra: dict = attrs.field(factory=dict)
    wall_time_s: float = 0.0
    protocol: str = "paper"
    protocol_extra: dict = attrs.field(factory=dict)
    faults: dict = attrs.field(factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (the CLI's ``--json`` object)."""
        d = attrs.asdict(self)
        d["comm_extra"] = _plain(self.comm_extra)
        d["protocol_extra"] = _plain(self.protocol_extra)
        d["faults"] = _plain(self.faults)
        return d


def _plain(extra: dict) -> dict:
    return {k: (float(v) if isinstance(v, (np.floating, float)) else v) for k, v in extra.items()}


def mean_or_none(values: np.ndarray) -> float | None:
    """The mean of ``values``, or None if there are none."""
    values = np.asarray(values, float)
    return float(values.mean()) if values.size else None


def action_interval(onsets: list[list[float]]) -> float | None:
    """Mean over junctions of the mean gap between consecutive green onsets (s)."""
    per = [float(np.mean(np.diff(o))) for o in onsets if len(o) >= 2]
    return float(np.mean(per)) if per else None
