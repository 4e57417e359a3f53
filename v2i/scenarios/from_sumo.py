"""A SUMO user's own scenario as a v2i :class:`~v2i.scenario.Scenario`.

``from_sumo(sumocfg=FILE)`` or ``from_sumo(net=FILE, routes=[...],
additional=[...])``: the files are read as SUMO reads them
(:mod:`v2i.scenarios.sumo_files`), the network picture comes from
:func:`~v2i.scenarios.sumo_picture.sumo_picture` and the demand from the
route files (:mod:`v2i.scenarios.sumo_demand`). The Scenario keeps the files
(``Scenario.sumo``), and the SUMO backend loads them as they are: no rebuild
of the network, the net's own traffic lights and link indices.

Demand where the files have none: random trips drawn by SUMO's own
``randomTrips.py`` (from the eclipse-sumo wheel) with a seed from the run's
demand stream, validated (``--validate``: every trip has a route), at
``demand`` veh/h over the whole network, or by default
:data:`DEFAULT_DENSITY` veh/h per km of road (randomTrips'
``--insertion-density``).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path

import attrs
import numpy as np

from .. import validate as v
from ..errors import BackendUnavailable, ConfigError
from ..scenario import Scenario
from .sumo_demand import FileDemand, read_demand
from .sumo_files import SumoFiles, files_from_paths, read_sumocfg
from .sumo_picture import sumo_picture

#: veh/h per km of road of the default random trips.
DEFAULT_DENSITY = 120.0
#: s, simulated time when neither the configuration nor the caller gives one.
DEFAULT_DURATION = 3600.0


def random_trips_script() -> Path:
    """``tools/randomTrips.py`` of the eclipse-sumo wheel."""
    from ..traffic.sumo_build import sumo_home

    path = sumo_home() / "tools" / "randomTrips.py"
    if not path.is_file():
        raise BackendUnavailable(f"randomTrips.py not found at {path} (reinstall eclipse-sumo)")
    return path


@attrs.frozen(kw_only=True)
class RandomTripsTool:
    """Random trips from SUMO's ``randomTrips.py``, seeded from the demand stream.

    Attributes
    ----------
    net : Path
    rate : float or None
        veh/h over the whole network (``--insertion-rate``); None: ``density``.
    density : float
        veh/h per km of road (``--insertion-density``).
    begin : float
        s, SUMO time of the run's start.
    """

    net: Path
    rate: float | None = None
    density: float = DEFAULT_DENSITY
    begin: float = 0.0

    def generate(self, network, duration, rng):
        """``(depart s, origin, destination)`` of the trips randomTrips draws for ``[0, duration)`` (s)."""
        depart, origin, destination, _ = self.expand(network, duration, rng)
        return depart, origin, destination

    def expand(self, network, duration: float, rng: np.random.Generator):
        """``(depart s, origin, destination, specs)`` of SUMO's ``randomTrips.py`` on the net for ``[0, duration)`` (s).

        The tool runs with a seed drawn from ``rng`` and ``--validate`` (duarouter
        routes every trip); ConfigError naming the net if it finds no trip.
        """
        seed = int(rng.integers(0, 2**31 - 1))
        with tempfile.TemporaryDirectory(prefix="v2i-trips-") as tmp:
            trips = Path(tmp) / "trips.trips.xml"
            out = Path(tmp) / "trips.rou.xml"  # the routed trips (duarouter, run by randomTrips)
            flow = (
                ["--insertion-rate", repr(self.rate)]
                if self.rate is not None
                else ["--insertion-density", repr(self.density)]
            )
            cmd = [
                sys.executable,
                str(random_trips_script()),
                "-n",
                str(self.net),
                "-o",
                str(trips),
                "-r",
                str(out),
                "-b",
                repr(self.begin),
                "-e",
                repr(self.begin + float(duration)),
                "--seed",
                str(seed),
                "--validate",
                "--vclass",
                "passenger",
                "--prefix",
                "rt",
                *flow,
            ]
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
            if proc.returncode != 0 or not out.is_file():
                msg = " ".join((proc.stderr or proc.stdout).split())[-600:]
                raise ConfigError(f"{self.net}: randomTrips.py found no random trips ({msg})")
            demand = read_demand([out], begin=self.begin, check_empty=False)
            return demand.expand(network, duration, rng)


def from_sumo(
    sumocfg: str | os.PathLike | None = None,
    *,
    net: str | os.PathLike | None = None,
    routes: str | Iterable[str] | None = None,
    additional: str | Iterable[str] | None = None,
    demand: float | None = None,
    penetration: float = 0.5,
    duration: float | None = None,
    equipped_junctions: float | Iterable[str] = 1.0,
    step_length: float | None = None,
    name: str | None = None,
) -> Scenario:
    """The Scenario of a ``.sumocfg``, or of a net with route and additional files.

    Parameters
    ----------
    sumocfg : path, optional
        A SUMO configuration; or give ``net`` (and ``routes``, ``additional``).
    net, routes, additional : path or list of paths
        Files as SUMO's ``-n``, ``-r`` and ``-a`` take them (lists may be
        comma-separated strings).
    demand : float, optional
        veh/h of random trips (randomTrips.py) when the files hold no
        vehicles; refused when they do.
    penetration : float
        Share of equipped vehicles, in [0, 1].
    duration : float, optional
        s; default the configuration's ``end - begin``, else
        :data:`DEFAULT_DURATION`.
    equipped_junctions : float or iterable of str
        Share of traffic lights with an RSU (drawn with the seed), or their ids.
    step_length : float, optional
        s, v2i's step (signals are set and vehicles read once per step);
        default 1 s, or the first multiple of the configuration's step
        length from 1 s on. SUMO runs with the configuration's own step
        length, several SUMO steps per v2i step.
    name : str, optional
        Default: the file's name without its suffixes.

    Raises
    ------
    ConfigError
        Missing files, bad routes, unknown types or edges, programs the
        picture cannot hold, an unknown junction; each message names the file
        and the element, and everything is checked here, before any run.
    """
    if (sumocfg is None) == (net is None):
        raise ConfigError("give either sumocfg or net (with routes and additional files), not both or neither")
    if sumocfg is not None:
        if routes or additional:
            raise ConfigError("--routes and --additional go with --net; a .sumocfg names its own files")
        files = read_sumocfg(sumocfg)
    else:
        files = files_from_paths(net, routes, additional)
    network = sumo_picture(files.net, files.additional)
    if not network.junctions:
        raise ConfigError(
            f"{files.net}: the network has no traffic light controlling road traffic (nothing to control)"
        )
    if duration is None:
        duration = (files.end - files.begin) if files.end is not None and files.end > files.begin else DEFAULT_DURATION
    v.check("duration", duration, v.positive)
    if step_length is None:
        # v2i's step (signals, vehicle states) is 1 s or the first multiple of
        # the configuration's SUMO step above it; SUMO runs its own step within.
        sl = files.step_length
        step_length = 1.0 if sl is None else (sl * math.ceil(1.0 / sl - 1e-9) if sl < 1.0 else sl)
    file_demand = read_demand(files.routes, files.additional, begin=files.begin)
    has_vehicles = bool(file_demand.sources)
    if demand is not None:
        v.check("demand", demand, v.positive)
        if has_vehicles:
            raise ConfigError(f"demand ({demand:g} veh/h) does not apply: the route files give the vehicles")
    if has_vehicles:
        demand_obj: object = file_demand
        # Expand once now so that bad routes or edges fail before any run.
        demand_obj.expand(network, float(duration), np.random.default_rng(0))
    else:
        demand_obj = RandomTripsTool(net=files.net, rate=demand, begin=files.begin)
    if isinstance(equipped_junctions, (int, float)) and not isinstance(equipped_junctions, bool):
        equipped: float | frozenset[str] = float(v.check("equipped_junctions", equipped_junctions, v.probability))
    else:
        equipped = frozenset([equipped_junctions] if isinstance(equipped_junctions, str) else equipped_junctions)
        valid = sorted(j.id for j in network.junctions)
        unknown = sorted(equipped - set(valid))
        if unknown:
            raise ConfigError(
                f"equipped_junctions: unknown traffic light id(s) {unknown} in {files.net} "
                f"(its lights: {', '.join(valid)})"
            )
    if name is None:
        base = Path(sumocfg if sumocfg is not None else files.net).name
        name = base.split(".")[0] or "sumo"
    return Scenario(
        name=name,
        network=network,
        demand=demand_obj,
        duration=float(duration),
        penetration=penetration,
        equipped_junctions=equipped,
        step_length=float(step_length),
        sumo=files,
    )


__all__ = ["FileDemand", "RandomTripsTool", "SumoFiles", "from_sumo"]
