"""Ready-made scenarios and importers, and the registry the run descriptions name them by.

``SCENARIOS`` maps a name (``--scenario NAME``, ``RunConfig.scenario``) to a
:class:`ScenarioBuilder`: the function that builds the scenario from the
run settings, and the settings that apply to it. A setting given to a
scenario it does not apply to is refused (``--demand`` on the grid, whose
demand is its zone table; ``--net`` with ``--scenario grid``), never
ignored.

========================  ==========================================================
scenario                  run settings that apply
========================  ==========================================================
``single-junction``       demand, penetration, equipped_junctions (0, 1 or ``C``),
                          duration (600 s), step_length (1 s)
``grid``                  penetration, equipped_junctions (share or ids),
                          duration (1800 s), step_length (1 s),
                          grid_size (``ROWSxCOLS``, 4x4)
``net``                   net_file (required; the net as it is, with SUMO's
                          randomTrips.py), demand (veh/h over the network),
                          penetration, equipped_junctions, duration (3600 s),
                          step_length (1 s)
``sumo``                  sumocfg, or net_file with routes and additional
                          (the user's files as they are), demand (random trips
                          where the files have no vehicles), penetration,
                          equipped_junctions, duration (the configuration's),
                          step_length
========================  ==========================================================
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import attrs

from ..errors import ConfigError, UnknownBackend
from ..registry import Registry
from ..scenario import Scenario
from .manhattan import manhattan_grid
from .single_junction import single_junction

#: Run settings a scenario may take (``RunConfig`` fields, ``--flags``).
SETTINGS = (
    "demand",
    "penetration",
    "equipped_junctions",
    "duration",
    "step_length",
    "net_file",
    "grid_size",
    "sumocfg",
    "routes",
    "additional",
)


@attrs.frozen
class ScenarioBuilder:
    """Builds a named scenario from run settings.

    Attributes
    ----------
    build : callable
        ``build(**settings) -> Scenario``, called with the settings of
        ``applies`` that were given (not None).
    applies : tuple of str
        The run settings this scenario takes (names of :data:`SETTINGS`).
    required : tuple of str
        Settings without which it cannot be built.
    """

    build: Callable[..., Scenario]
    applies: tuple[str, ...]
    required: tuple[str, ...] = ()

    def __call__(self, name: str, settings: Mapping[str, Any]) -> Scenario:
        """The scenario ``name`` built from ``settings`` (None values: not given).

        Raises ConfigError for a setting it does not take or a required one missing.
        """
        given = {k: val for k, val in settings.items() if val is not None}
        extra = [k for k in given if k not in self.applies]
        if extra:
            takers = [n for n in SCENARIOS.names() if extra[0] in SCENARIOS.get(n).applies]
            hint = f"; scenario {' or '.join(map(repr, takers))} takes it" if takers else ""
            raise ConfigError(
                f"{extra[0]} does not apply to scenario {name!r} (it takes: {', '.join(self.applies)}){hint}"
            )
        missing = [k for k in self.required if k not in given]
        if missing:
            raise ConfigError(f"scenario {name!r} needs {missing[0]}")
        return self.build(**given)


def _grid(*, equipped_junctions=None, grid_size=None, **kw) -> Scenario:
    if grid_size is not None:
        from .manhattan import parse_grid

        kw["rows"], kw["cols"] = parse_grid(grid_size)
    if isinstance(equipped_junctions, (tuple, list, frozenset, set)):
        kw["junctions"] = list(equipped_junctions)
    elif equipped_junctions is not None:
        kw["equipped_junctions"] = equipped_junctions
    return manhattan_grid(**kw)


def _net(*, net_file, **kw) -> Scenario:
    # The net's file as it is, with random trips from SUMO's randomTrips.py (scenario 'sumo' without routes).
    return _sumo_files(net_file=net_file, **kw)


def _sumo_files(*, sumocfg=None, net_file=None, routes=None, additional=None, **kw) -> Scenario:
    from .from_sumo import from_sumo

    if sumocfg is not None and (net_file is not None or routes or additional):
        raise ConfigError(
            "sumocfg names its own net, route and additional files: give it alone, "
            "or net_file with routes and additional"
        )
    if sumocfg is None and net_file is None:
        raise ConfigError(
            "scenario 'sumo' needs sumocfg, or net_file (with routes and additional): routes and "
            "additional files need the net they run on"
        )
    return from_sumo(sumocfg, net=net_file, routes=routes, additional=additional, **kw)


SCENARIOS: Registry[ScenarioBuilder] = Registry("scenario", axis="scenarios", error=UnknownBackend)
SCENARIOS.register(
    "single-junction",
    ScenarioBuilder(single_junction, ("demand", "penetration", "equipped_junctions", "duration", "step_length")),
    help="one junction, two one-lane approaches (docs/scenarios.md)",
)
SCENARIOS.register(
    "grid",
    ScenarioBuilder(_grid, ("penetration", "equipped_junctions", "duration", "step_length", "grid_size")),
    help="the Manhattan grid and its zone-to-zone demand (docs/scenarios.md)",
)
SCENARIOS.register(
    "net",
    ScenarioBuilder(
        _net, ("net_file", "demand", "penetration", "equipped_junctions", "duration", "step_length"), ("net_file",)
    ),
    help="a SUMO .net.xml as it is (--net FILE) with random trips from SUMO's randomTrips.py (docs/backends.md)",
)
SCENARIOS.register(
    "sumo",
    ScenarioBuilder(
        _sumo_files,
        (
            "sumocfg",
            "net_file",
            "routes",
            "additional",
            "demand",
            "penetration",
            "equipped_junctions",
            "duration",
            "step_length",
        ),
    ),
    help="a SUMO user's own files as they are: --sumocfg FILE, or --net FILE --routes FILE[,FILE] (docs/backends.md)",
)


def build(name: str, **settings: Any) -> Scenario:
    """The scenario registered as ``name``, built from run settings (None: the scenario's default)."""
    return SCENARIOS.get(name)(name, settings)


__all__ = ["SCENARIOS", "SETTINGS", "ScenarioBuilder", "build", "manhattan_grid", "single_junction"]
