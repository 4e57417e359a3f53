"""Demand from SUMO route files: vehicles, trips, flows, routes and vehicle types.

:func:`read_demand` reads the route files (and the demand inside additional
files, where SUMO also accepts it) into a :class:`FileDemand`. Its
:meth:`FileDemand.expand` turns it into one row per vehicle with the run's
demand stream, so that SUMO and the automaton face the same vehicles:

* ``<vehicle>`` and ``<trip>``: one row each, at their ``depart``;
* ``<flow>``: ``period`` (or ``vehsPerHour``/``perHour``, or ``number``
  over ``[begin, end)``) gives departures ``begin + k * period`` as SUMO's
  own expansion; ``period="exp(rate)"`` draws exponential headways and
  ``probability`` a Bernoulli trial every second, from the seed;
* a ``route`` naming a ``<routeDistribution>`` and a ``type`` naming a
  ``<vTypeDistribution>`` are drawn per vehicle from the seed by their
  probabilities.

Each row keeps its route (edge ids) or its trip ends (``from``, ``to``,
``via``), its vehicle type and its other attributes (``departLane``,
``departSpeed``, ...) and child elements (``<stop>``, ``<param>``), which the
SUMO backend writes back as one ``<vehicle>`` or ``<trip>`` each. Persons
and containers are not part of v2i's demand and are left out.

Bad input (ConfigError naming the file and the element): an edge that is not
in the network, an unknown route or vehicle type, a route file with nothing
in it, a departure that is not a time.
"""

from __future__ import annotations

import gzip
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import attrs
import numpy as np

from ..errors import ConfigError
from .sumo_files import sumo_time

#: SUMO's built-in vehicle types.
BUILTIN_TYPES = frozenset(
    {
        "DEFAULT_VEHTYPE",
        "DEFAULT_PEDTYPE",
        "DEFAULT_BIKETYPE",
        "DEFAULT_TAXITYPE",
        "DEFAULT_RAILTYPE",
        "DEFAULT_CONTAINERTYPE",
    }
)
#: Attributes of a flow or vehicle that v2i's expansion replaces.
_OWN = frozenset(
    {
        "id",
        "depart",
        "route",
        "type",
        "from",
        "to",
        "via",
        "begin",
        "end",
        "period",
        "number",
        "probability",
        "vehsPerHour",
        "perHour",
        "fromJunction",
        "toJunction",
        "fromTaz",
        "toTaz",
    }
)
_PEOPLE = frozenset({"person", "personFlow", "container", "containerFlow"})


@attrs.frozen(kw_only=True)
class VehicleSpec:
    """One vehicle of the files, as SUMO will get it.

    Attributes
    ----------
    name : str
        Its id in the files (``flow.k`` for the k-th vehicle of a flow).
    vtype : str
        Vehicle type id.
    edges : tuple of str
        Its route, or ``()`` for a trip (routed by SUMO at insertion).
    origin, destination : str
        First and last edge.
    via : tuple of str
        Edges a trip must pass.
    attrs : tuple of (str, str)
        Other attributes, written back as they are.
    children : str
        Child elements (``<stop>``, ``<param>``) as XML text.
    """

    name: str
    vtype: str
    edges: tuple[str, ...]
    origin: str
    destination: str
    via: tuple[str, ...] = ()
    attrs: tuple[tuple[str, str], ...] = ()
    children: str = ""


@attrs.frozen(kw_only=True)
class _Source:
    """A vehicle, trip or flow element, parsed."""

    kind: str  # vehicle, trip, flow
    name: str
    where: str
    vtype: str
    route: str | None  # route or routeDistribution id
    edges: tuple[str, ...]  # inline route
    origin: str | None
    destination: str | None
    via: tuple[str, ...]
    depart: float | None
    begin: float = 0.0
    end: float = math.inf
    period: float | None = None
    rate: float | None = None  # exp(rate) headways, 1/s
    probability: float | None = None
    number: int | None = None
    attrs: tuple[tuple[str, str], ...] = ()
    children: str = ""


@attrs.frozen(kw_only=True)
class FileDemand:
    """The demand of SUMO route files (see the module docstring).

    Attributes
    ----------
    sources : tuple
        Vehicles, trips and flows, in file order.
    routes : dict
        Route id -> edge ids.
    route_dists : dict
        Route distribution id -> (route ids, probabilities).
    vtypes : tuple of str
        Vehicle type elements (XML text) from the route files, written back
        for SUMO.
    type_dists : dict
        Type distribution id -> (type ids, probabilities).
    files : tuple of str
        The files read.
    """

    sources: tuple = ()
    routes: dict = attrs.field(factory=dict)
    route_dists: dict = attrs.field(factory=dict)
    vtypes: tuple[str, ...] = ()
    type_ids: frozenset = frozenset()
    type_dists: dict = attrs.field(factory=dict)
    files: tuple[str, ...] = ()
    begin: float = 0.0

    def generate(self, network, duration, rng):
        """``(depart s, origin, destination)`` of the files' vehicles departing in ``[0, duration)`` (s)."""
        depart, origin, destination, _ = self.expand(network, duration, rng)
        return depart, origin, destination

    def expand(self, network, duration: float, rng: np.random.Generator):
        """``(depart s, origin, destination, specs)``: one row per vehicle departing in ``[0, duration)``.

        Times are from the run's start (the configuration's ``begin``).
        """
        idx = network.edge_index
        deps: list[float] = []
        specs: list[VehicleSpec] = []
        horizon = self.begin + float(duration)
        for src in self.sources:
            for name, t in self._times(src, horizon, rng):
                if t < self.begin or t >= horizon:
                    continue
                edges = src.edges
                if src.route is not None:
                    rid = src.route
                    if rid in self.route_dists:
                        ids, p = self.route_dists[rid]
                        rid = ids[int(rng.choice(len(ids), p=p))] if len(ids) > 1 else ids[0]
                    edges = self.routes[rid]
                vtype = src.vtype
                if vtype in self.type_dists:
                    ids, p = self.type_dists[vtype]
                    vtype = ids[int(rng.choice(len(ids), p=p))] if len(ids) > 1 else ids[0]
                origin = edges[0] if edges else src.origin
                dest = edges[-1] if edges else src.destination
                for e in (*edges, origin, dest, *src.via):
                    if e not in idx:
                        raise ConfigError(
                            f"{src.where}: {src.kind} {src.name!r} uses edge {e!r}, which is not in "
                            "the network (or no road vehicle may use it)"
                        )
                deps.append(t - self.begin)
                specs.append(
                    VehicleSpec(
                        name=name,
                        vtype=vtype,
                        edges=tuple(edges),
                        origin=origin,
                        destination=dest,
                        via=src.via,
                        attrs=src.attrs,
                        children=src.children,
                    )
                )
        depart = np.array(deps, dtype=float)
        origin = np.array([idx[s.origin] for s in specs], dtype=int)
        destination = np.array([idx[s.destination] for s in specs], dtype=int)
        return depart, origin, destination, specs

    @staticmethod
    def _times(src: _Source, horizon: float, rng: np.random.Generator):
        if src.kind != "flow":
            yield src.name, float(src.depart)
            return
        end = min(src.end, horizon)
        limit = src.number if src.number is not None else math.inf
        k = 0
        if src.probability is not None:
            t = src.begin
            while t < end and k < limit:
                if rng.random() < src.probability:
                    yield f"{src.name}.{k}", t
                    k += 1
                t += 1.0
            return
        if src.rate is not None:
            t = src.begin
            while k < limit:
                t += rng.exponential(1.0 / src.rate)
                if t >= end:
                    return
                yield f"{src.name}.{k}", t
                k += 1
            return
        period = src.period
        if period is None:  # number over [begin, end)
            if src.number is None or not math.isfinite(src.end):
                return
            period = (src.end - src.begin) / max(src.number, 1)
        while k < limit:
            t = src.begin + k * period
            if t >= end:
                return
            yield f"{src.name}.{k}", t
            k += 1


def _open(path: Path):
    return gzip.open(path) if str(path).endswith(".gz") else open(path, "rb")


def _float(el, name: str, where: str, default=None):
    value = el.get(name)
    if value is None:
        return default
    try:
        return float(value)
    except ValueError:
        raise ConfigError(f"{where}: <{el.tag} id={el.get('id')!r}> {name}={value!r} is not a number") from None


def _probs(weights: list[float], where: str) -> np.ndarray:
    w = np.array(weights, dtype=float)
    if w.sum() <= 0:
        w = np.ones(len(weights))
    return w / w.sum()


def read_demand(
    route_files: Sequence[Path], additional: Sequence[Path] = (), *, begin: float = 0.0, check_empty: bool = True
) -> FileDemand:
    """Read the demand of ``route_files`` and of ``additional`` (see the module docstring).

    Raises
    ------
    ConfigError
        A file that is not readable XML, an empty route file, an unknown route
        or vehicle type, an element SUMO would refuse; the message names the
        file and the element.
    """
    routes: dict[str, tuple[str, ...]] = {}
    route_dists: dict[str, tuple[list[str], np.ndarray]] = {}
    vtypes: list[str] = []
    type_ids: set[str] = set(BUILTIN_TYPES)
    type_dists: dict[str, tuple[list[str], np.ndarray]] = {}
    raw: list[tuple[ET.Element, str]] = []
    files = [(Path(f), False) for f in additional] + [(Path(f), True) for f in route_files]
    for path, is_route_file in files:
        try:
            with _open(path) as fh:
                root = ET.parse(fh).getroot()
        except (ET.ParseError, OSError, EOFError) as e:
            raise ConfigError(f"{path}: not a readable route file ({e})") from e
        where = str(path)
        n_items = 0
        for el in _elements(root):
            tag = el.tag
            if tag == "vType":
                n_items += 1
                type_ids.add(el.get("id"))
                if is_route_file:
                    vtypes.append(ET.tostring(el, encoding="unicode").strip())
            elif tag == "vTypeDistribution":
                n_items += 1
                did = el.get("id")
                members, weights = [], []
                for t in el:
                    if t.tag == "vType":
                        type_ids.add(t.get("id"))
                        members.append(t.get("id"))
                        weights.append(_float(t, "probability", where, 1.0))
                        if is_route_file:
                            vtypes.append(ET.tostring(t, encoding="unicode").strip())
                if el.get("vTypes"):
                    members = el.get("vTypes").split()
                    probs = el.get("probabilities")
                    weights = [float(x) for x in probs.split()] if probs else [1.0] * len(members)
                if not members:
                    raise ConfigError(f"{where}: <vTypeDistribution id={did!r}> has no vehicle types")
                type_dists[did] = (members, _probs(weights, where))
                type_ids.add(did)
            elif tag == "route":
                n_items += 1
                rid = el.get("id")
                if rid is None or el.get("edges") is None:
                    raise ConfigError(f"{where}: a <route> needs id and edges (got {el.attrib})")
                routes[rid] = tuple(el.get("edges").split())
            elif tag == "routeDistribution":
                n_items += 1
                did = el.get("id")
                members, weights = [], []
                for k, r in enumerate(el):
                    if r.tag != "route":
                        continue
                    rid = r.get("refId") or r.get("id") or f"{did}#{k}"
                    if r.get("edges") is not None:
                        routes[rid] = tuple(r.get("edges").split())
                    members.append(rid)
                    weights.append(_float(r, "probability", where, 1.0))
                if el.get("routes"):
                    members = el.get("routes").split()
                    probs = el.get("probabilities")
                    weights = [float(x) for x in probs.split()] if probs else [1.0] * len(members)
                if not members:
                    raise ConfigError(f"{where}: <routeDistribution id={did!r}> has no routes")
                route_dists[did] = (members, _probs(weights, where))
            elif tag in ("vehicle", "trip", "flow"):
                n_items += 1
                raw.append((el, where))
            elif tag in _PEOPLE:
                n_items += 1
        if is_route_file and check_empty and n_items == 0:
            raise ConfigError(f"{where}: the route file holds no vehicle, trip, flow, route or vehicle type")
    for did, (members, _) in route_dists.items():
        for rid in members:
            if rid not in routes:
                raise ConfigError(f"routeDistribution {did!r}: unknown route {rid!r}")
    sources = tuple(_source(el, where, routes, route_dists, type_ids) for el, where in raw)
    return FileDemand(
        sources=sources,
        routes=routes,
        route_dists=route_dists,
        vtypes=tuple(vtypes),
        type_ids=frozenset(type_ids),
        type_dists=type_dists,
        files=tuple(str(p) for p, _ in files),
        begin=float(begin),
    )


def _elements(root: ET.Element):
    """Top-level demand elements, also inside ``<interval>`` blocks."""
    for el in root:
        if el.tag == "interval":
            yield from el
        else:
            yield el


def _source(el: ET.Element, where: str, routes, route_dists, type_ids) -> _Source:
    tag, name = el.tag, el.get("id", "?")
    here = f"{where}: <{tag} id={name!r}>"
    vtype = el.get("type", "DEFAULT_VEHTYPE")
    if vtype not in type_ids:
        raise ConfigError(f"{here}: unknown vehicle type {vtype!r}")
    if el.get("fromJunction") or el.get("toJunction") or el.get("fromTaz") or el.get("toTaz"):
        raise ConfigError(f"{here}: trips between junctions or TAZ are not supported; give from/to edges")
    route = el.get("route")
    edges: tuple[str, ...] = ()
    children = []
    for c in el:
        if c.tag == "route" and c.get("edges"):
            edges = tuple(c.get("edges").split())
        elif c.tag == "routeDistribution":
            raise ConfigError(f"{here}: an embedded <routeDistribution> is not supported; define it at top level")
        else:
            children.append(ET.tostring(c, encoding="unicode").strip())
    if route is not None and route not in routes and route not in route_dists:
        raise ConfigError(f"{here}: unknown route {route!r}")
    origin, dest = el.get("from"), el.get("to")
    if route is None and not edges:
        if origin is None or dest is None:
            raise ConfigError(f"{here}: needs a route, or from and to edges")
    via = tuple((el.get("via") or "").split())
    extra = tuple((k, v) for k, v in el.attrib.items() if k not in _OWN)
    common = dict(
        name=name,
        where=where,
        vtype=vtype,
        route=route,
        edges=edges,
        origin=origin,
        destination=dest,
        via=via,
        attrs=extra,
        children="".join(children),
    )
    if tag != "flow":
        dep = el.get("depart")
        if dep is None:
            raise ConfigError(f"{here}: needs a depart time")
        return _Source(kind=tag, depart=sumo_time(dep, here), **common)
    begin = sumo_time(el.get("begin", "0"), here)
    end = sumo_time(el.get("end"), here) if el.get("end") is not None else begin + 86400.0
    number = int(el.get("number")) if el.get("number") is not None else None
    period = rate = prob = None
    text = el.get("period")
    if text is not None:
        text = text.strip()
        if text.startswith("exp(") and text.endswith(")"):
            rate = float(text[4:-1])
        else:
            period = float(text)
    elif el.get("vehsPerHour") is not None or el.get("perHour") is not None:
        vph = float(el.get("vehsPerHour") or el.get("perHour"))
        if vph <= 0:
            number = 0
        period = 3600.0 / vph if vph > 0 else 1.0
    elif el.get("probability") is not None:
        prob = float(el.get("probability"))
    elif number is None:
        raise ConfigError(f"{here}: needs period, vehsPerHour, probability or number")
    if el.get("end") is None and number is not None and period is not None:
        end = math.inf
    return _Source(
        kind="flow",
        depart=None,
        begin=begin,
        end=end,
        period=period,
        rate=rate,
        probability=prob,
        number=number,
        **common,
    )
