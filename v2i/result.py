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


@attrs.frozen
class Indicator:
    """The definition of one field of :class:`Result`.

    Attributes
    ----------
    name : str
        The field of :class:`Result` (and the key of ``v2i run --json``, the store's column).
    unit : str
        Its unit (``s``, ``bit/s``, ``vehicles``, ...; ``-`` for a ratio, empty for a name).
    group : str
        ``traffic``, ``communication``, ``protocol``, ``faults``, ``security`` or ``description`` (what ran).
    definition : str
        What the code computes, T being the simulated time at the end of the run (s).
    """

    name: str
    unit: str
    group: str
    definition: str


#: Every field of :class:`Result`, in its order, with its exact definition: the one list the
#: indicator reference (docs/reference/indicators.rst) is generated from.
INDICATORS = (
    Indicator("scenario", "", "description", "the scenario's name"),
    Indicator("traffic", "", "description", "the traffic backend's registry name"),
    Indicator("comm", "", "description", "the comm backend's registry name"),
    Indicator("controller", "", "description", "the controller's registry name (or its class name)"),
    Indicator("source", "", "description", "the information source the controllers read"),
    Indicator("seed", "", "description", "the run's seed"),
    Indicator("duration", "s", "description", "T, the simulated time of the run"),
    Indicator("penetration", "-", "description", "share of the vehicles that are equipped"),
    Indicator("equipped_junctions", "junctions", "description", "how many junctions have an RSU"),
    Indicator("junctions", "junctions", "description", "how many junctions the network has"),
    Indicator("inserted", "vehicles", "traffic", "vehicles that entered the network by T"),
    Indicator("ended", "vehicles", "traffic", "vehicles that arrived at the end of their destination edge by T"),
    Indicator(
        "running",
        "vehicles",
        "traffic",
        "vehicles in the network at T; ``inserted = ended + running`` holds at every step",
    ),
    Indicator(
        "waiting",
        "vehicles",
        "traffic",
        "vehicles whose departure time has passed but that have not entered by T (their origin edge was full)",
    ),
    Indicator("ended_ratio", "-", "traffic", "``ended / inserted`` (null if nothing was inserted)"),
    Indicator("mean_travel_time", "s", "traffic", "mean of (arrival time - insertion time) over the ended vehicles"),
    Indicator("mean_travel_time_equipped", "s", "traffic", "the same over the ended equipped vehicles"),
    Indicator("mean_travel_time_unequipped", "s", "traffic", "the same over the ended unequipped vehicles"),
    Indicator(
        "mean_insertion_delay",
        "s",
        "traffic",
        "mean of (insertion time - scheduled departure) over the inserted vehicles, kept apart from the travel time",
    ),
    Indicator(
        "mean_action_interval",
        "s",
        "traffic",
        "for each junction, the mean time between consecutive green onsets of a new state, the first green "
        "at t = 0 included; then the mean over the junctions with at least two onsets. The open-loop "
        "program gives 45 s",
    ),
    Indicator("mean_action_interval_equipped", "s", "traffic", "the same over the equipped junctions only"),
    Indicator(
        "tcp_delay_mean",
        "s",
        "communication",
        "mean end-to-end delay of the TCP application messages: the sum over delivered messages of (time "
        "delivered to the peer application - time the sending application handed it over), divided by the "
        "number delivered (null when none was delivered)",
    ),
    Indicator(
        "rsu_throughput_bps",
        "bit/s",
        "communication",
        "8 x the bytes of TCP application payload delivered to RSUs, divided by T (null when no TCP message was sent)",
    ),
    Indicator(
        "app_data_rate_bps",
        "bit/s",
        "communication",
        "8 x the bytes of TCP application payload sent by vehicles, divided by T (null when no TCP message was sent)",
    ),
    Indicator(
        "messages_sent",
        "messages",
        "communication",
        "UDP datagrams sent (a broadcast counts once) + TCP application messages sent",
    ),
    Indicator(
        "messages_delivered",
        "messages",
        "communication",
        "UDP receptions (a broadcast heard by three nodes counts three) + TCP messages delivered in order to the peer",
    ),
    Indicator(
        "tcp_delivery_ratio",
        "-",
        "communication",
        "TCP application messages delivered / sent (null when no TCP message was sent)",
    ),
    Indicator("connections_opened", "connections", "communication", "TCP connections the vehicles opened"),
    Indicator(
        "connections_established",
        "connections",
        "communication",
        "of those, the ones whose handshake completed",
    ),
    Indicator(
        "comm_extra",
        "",
        "communication",
        "the comm backend's own counters (frames, collisions, retries, events, ...), by name",
    ),
    Indicator(
        "traffic_extra",
        "",
        "description",
        "settings of the traffic backend that the run description does not show, e.g. SUMO's vehicle type",
    ),
    Indicator(
        "wall_time_s",
        "s",
        "description",
        "the wall-clock time of the run, the only field that differs between two runs with the same seed",
    ),
    Indicator("protocol", "", "description", "the V2I application protocol's registry name"),
    Indicator("protocol_extra", "", "protocol", "the protocol's own counters, by name"),
    Indicator(
        "faults",
        "",
        "faults",
        "counters of the faults of the run (docs/faults.md): with a fault set, ``rsu_outage`` / "
        "``radio_blackout`` windows begun and the messages they lost (``rsu_outage_lost``, "
        "``radio_blackout_lost``), ``disconnect`` (connections broken mid-report), ``malformed_injected``, "
        "``fallback`` (junction fallbacks to the program) and ``fallback_s`` (s, junction-seconds in "
        "fallback); with or without, ``malformed_rejected.REASON`` for each reason the RSUs rejected a "
        "message for (empty: no fault, nothing rejected)",
    ),
    Indicator(
        "readings",
        "",
        "description",
        "the election's readings of the run, ``priority_clock``, ``lead``, ``map_sync`` and ``on_failure`` "
        '(docs/model.md, "Readings of the algorithm")',
    ),
    Indicator(
        "preset",
        "",
        "description",
        'the preset of the run (``--preset``, docs/backends.md, "The paper\'s baseline"), None for none',
    ),
    Indicator("attack", "", "security", "the attack of the run (docs/security.md), None for none"),
    Indicator("defence", "", "security", "the RSUs' defences, in the order of their checks (empty: none)"),
    Indicator(
        "rejected",
        "messages",
        "security",
        "messages the RSUs' defences rejected, by reason (every reason of the defences on, zeros included; "
        "empty without defences; docs/security.md)",
    ),
    Indicator(
        "attack_extra",
        "",
        "security",
        "the attack's counters: ``attackers`` (vehicles or roadside units) and ``attack_messages`` "
        "(messages they changed or sent)",
    ),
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

    The Attributes section below is generated from :data:`INDICATORS`, where
    every field's unit and exact definition is written once.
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
    readings: dict = attrs.field(factory=dict)
    preset: str | None = None
    attack: str | None = None
    defence: list = attrs.field(factory=list)
    rejected: dict = attrs.field(factory=dict)
    attack_extra: dict = attrs.field(factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (the CLI's ``--json`` object)."""
        d = attrs.asdict(self)
        d["comm_extra"] = _plain(self.comm_extra)
        d["protocol_extra"] = _plain(self.protocol_extra)
        d["faults"] = _plain(self.faults)
        return d


def _attributes_section() -> str:
    """The numpy-style Attributes section of :class:`Result`, from :data:`INDICATORS`."""
    types = {f.name: f.type for f in attrs.fields(Result)}
    lines = ["", "Attributes", "----------"]
    for ind in INDICATORS:
        if ind.unit and ind.unit != "-":
            text = f"{ind.unit}, {ind.definition}"
        else:
            text = ind.definition[:1].upper() + ind.definition[1:]
        lines += [f"{ind.name} : {types[ind.name]}", f"    {text}."]
    return "\n".join("    " + line if line else "" for line in lines) + "\n"


Result.__doc__ = (Result.__doc__ or "").rstrip() + "\n" + _attributes_section()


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
