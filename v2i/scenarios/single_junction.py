"""The paper's single junction (docs/scenarios.md): one signalised junction with two perpendicular one-lane approaches."""

from __future__ import annotations

import warnings
from collections.abc import Iterable

from .. import validate as v
from ..errors import ConfigError
from ..scenario import ConstantHeadway, Flow, Junction, Network, Node, Phase, Scenario, edges_between

#: veh/h per incoming lane: the scenario's default demand, also the demand of ``v2i demo``
#: and of the README's examples (docs/scenarios.md).
DEFAULT_DEMAND = 600.0

#: Id of the scenario's one junction.
JUNCTION = "C"

_UNSET = object()


def single_junction(
    demand: float = DEFAULT_DEMAND,
    penetration: float = 0.5,
    *,
    duration: float = 600.0,
    equipped_junctions: float | Iterable[str] = 1.0,
    equipped: object = _UNSET,
    edge_length: float = 300.0,
    speed_limit: float = 13.89,
    cycle: float = 90.0,
    yellow: float = 3.0,
    step_length: float = 1.0,
) -> Scenario:
    """The paper's one-junction scenario (docs/scenarios.md, section "The single junction").

    Two incoming one-lane edges of ``edge_length`` (from the west, ``W2C``,
    and from the south, ``S2C``) cross at junction ``C`` and continue straight
    onto outgoing edges ``C2E`` and ``C2N`` (600 m trips). Each approach gets
    ``demand`` veh/h at constant headways from t = 0. The open-loop program
    gives each approach ``cycle / 2 - yellow`` s of green then ``yellow`` s of
    yellow (42 + 3 s for the 90 s cycle).

    Parameters
    ----------
    demand : float
        veh/h per incoming lane, >= 0.
    penetration : float
        Share of equipped vehicles, in [0, 1].
    duration : float
        s, simulated time (600 s in the paper).
    equipped_junctions : float or iterable of str
        Share of junctions with an RSU, as in every scenario: 1 (the
        default) or 0, or the ids of the equipped junctions (``("C",)`` or
        ``()``).
    equipped : bool, optional
        Deprecated spelling of ``equipped_junctions`` (``True`` is 1,
        ``False`` 0); warns with :class:`DeprecationWarning`.
    edge_length : float
        m, length of each of the four edges.
    speed_limit : float
        m/s (13.89 m/s = 50 km/h).
    cycle, yellow : float
        s, open-loop cycle and yellow time.
    step_length : float
        s, traffic step (1 s as in the paper's coupling).
    """
    for name, value, rule in (
        ("demand", demand, v.demand),
        ("edge_length", edge_length, v.positive),
        ("speed_limit", speed_limit, v.positive),
        ("cycle", cycle, v.positive),
        ("yellow", yellow, v.non_negative),
    ):
        v.check(name, value, rule)
    if equipped is not _UNSET:
        warnings.warn(
            "single_junction(equipped=...) is deprecated: use equipped_junctions=1 or 0, as in every scenario",
            DeprecationWarning,
            stacklevel=2,
        )
        if not isinstance(equipped, bool):
            raise ConfigError(f"equipped must be True or False, got {equipped!r}")
        equipped_junctions = 1.0 if equipped else 0.0
    share = equipped_share(equipped_junctions)
    green = cycle / 2 - yellow
    if green <= 0:
        raise ConfigError(f"yellow ({yellow} s) must be shorter than half the cycle ({cycle / 2} s)")
    L = float(edge_length)
    nodes = {
        "W": Node("W", -L, 0.0),
        "C": Node("C", 0.0, 0.0),
        "E": Node("E", L, 0.0),
        "S": Node("S", 0.0, -L),
        "N": Node("N", 0.0, L),
    }
    edges = edges_between(
        nodes, [("W2C", "W", "C"), ("C2E", "C", "E"), ("S2C", "S", "C"), ("C2N", "C", "N")], speed_limit
    )
    junction = Junction(
        id="C",
        x=0.0,
        y=0.0,
        incoming=("W2C", "S2C"),
        outgoing=("C2E", "C2N"),
        phases=(
            Phase(green={"W2C"}, duration=green, yellow=yellow),
            Phase(green={"S2C"}, duration=green, yellow=yellow),
        ),
    )
    network = Network(
        nodes=tuple(nodes.values()),
        edges=tuple(edges),
        junctions=(junction,),
        connections=(("W2C", "C2E"), ("S2C", "C2N")),
    )
    flows = ConstantHeadway(
        (
            Flow(origin="W2C", destination="C2E", rate=demand),
            Flow(origin="S2C", destination="C2N", rate=demand),
        )
    )
    return Scenario(
        name="single-junction",
        network=network,
        demand=flows,
        duration=duration,
        penetration=penetration,
        equipped_junctions=share,
        step_length=step_length,
    )


def equipped_share(value: object) -> float:
    """The single junction's ``equipped_junctions`` as 1.0 or 0.0.

    Parameters
    ----------
    value : float or iterable of str
        0 or 1 (a share: the one junction has an RSU or not), or the ids of
        the equipped junctions (a subset of ``{"C"}``).

    Raises
    ------
    ConfigError
        Another share (one junction cannot be half equipped) or an unknown id.
    """
    if isinstance(value, str):
        value = (value,)
    if isinstance(value, (tuple, list, set, frozenset)):
        unknown = sorted(set(value) - {JUNCTION})
        if unknown:
            raise ConfigError(f"equipped_junctions names unknown junction(s) {unknown} (junctions: {JUNCTION})")
        return 1.0 if JUNCTION in value else 0.0
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value in (0, 1):
        return float(value)
    raise ConfigError(f"equipped_junctions must be 0 or 1 (or {JUNCTION}) for the single junction, got {value!r}")
