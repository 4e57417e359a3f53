"""What SUMO loads for a user's own scenario: their files, and the run's vehicles.

The net and the additional files are handed to SUMO as they are, with two
exceptions that keep a run from touching the user's directory or loading
vehicles twice: an additional file that holds demand (vehicles, flows,
routes) or names output files is copied into the run's temporary directory
without its demand and with its outputs written there. The vehicles are the
run's trips, one ``<vehicle>`` (with its route) or ``<trip>`` per row of
:class:`~v2i.scenario.Trips`, id = row number, sorted by departure, with the
user's vehicle types (copied from the route files), attributes and child
elements (:class:`~v2i.scenarios.sumo_demand.VehicleSpec`); flows have been
expanded with the run's seed, so the automaton runs the same vehicles.

Options: the configuration's own (``SumoFiles.options``), then v2i's
``--begin``, ``--step-length``, ``--seed`` and, where the configuration does
not set it, the backend's ``--time-to-teleport``.
"""

from __future__ import annotations

import gzip
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ..errors import ConfigError
from ..scenario import Trips

#: SUMO options for every simulation v2i starts: no console logs and no XML
#: schema validation (v2i reads results through libsumo and checks the
#: user's files itself, with errors naming the file and the element).
QUIET_ARGS = (
    "--no-step-log",
    "true",
    "--duration-log.disable",
    "true",
    "--no-warnings",
    "true",
    "--xml-validation",
    "never",
)

#: Demand elements left out of the copy of an additional file (the trips carry them).
_DEMAND = frozenset(
    {
        "vehicle",
        "trip",
        "flow",
        "route",
        "routeDistribution",
        "person",
        "personFlow",
        "container",
        "containerFlow",
        "interval",
    }
)
#: Attributes naming an output file.
_OUTPUT_ATTRS = ("file", "dest", "output")


def routes_xml(trips: Trips, vtypes: tuple[str, ...], begin: float) -> str:
    """The route file of the run's vehicles (see the module docstring)."""
    if trips.specs is None:
        raise ConfigError("the trips of a SUMO-file scenario carry their vehicles (Trips.specs)")
    lines = ["<routes>", *("  " + t for t in vtypes)]
    for k, spec in enumerate(trips.specs):
        extra = "".join(f" {a}={quoteattr(v)}" for a, v in spec.attrs)
        head = f'id="{k}" type={quoteattr(spec.vtype)} depart="{begin + float(trips.depart[k])!r}"'
        if spec.edges:
            lines.append(
                f"  <vehicle {head}{extra}><route edges={quoteattr(' '.join(spec.edges))}/>{spec.children}</vehicle>"
            )
        else:
            via = f" via={quoteattr(' '.join(spec.via))}" if spec.via else ""
            lines.append(
                f"  <trip {head} from={quoteattr(spec.origin)} to={quoteattr(spec.destination)}{via}"
                f"{extra}>{spec.children}</trip>"
            )
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def _read(path: Path) -> ET.Element:
    try:
        with gzip.open(path) if str(path).endswith(".gz") else open(path, "rb") as fh:
            return ET.parse(fh).getroot()
    except (ET.ParseError, OSError, EOFError) as e:
        raise ConfigError(f"{path}: not a readable additional file ({e})") from e


def additional_files(files, tmp: Path) -> list[str]:
    """Additional files for SUMO: the user's own, or a copy where they hold demand or outputs."""
    out = []
    for k, path in enumerate(files.additional):
        root = _read(path)
        touch = any(el.tag in _DEMAND for el in root) or any(
            a in el.attrib for el in root.iter() for a in _OUTPUT_ATTRS
        )
        if not touch:
            out.append(str(path))
            continue
        for el in list(root):
            if el.tag in _DEMAND:
                root.remove(el)
        for el in root.iter():
            for a in _OUTPUT_ATTRS:
                if a in el.attrib:
                    el.set(a, str(tmp / f"out{k}-{Path(el.get(a)).name}"))
        copy = tmp / f"add{k}-{Path(path).name.removesuffix('.gz')}"
        ET.ElementTree(root).write(copy, encoding="unicode")
        out.append(str(copy))
    return out


def options(
    files,
    trips: Trips,
    tmp: Path,
    *,
    step_length: float,
    seed: int,
    time_to_teleport: float,
    vtypes: tuple[str, ...] = (),
    extra: tuple[str, ...] = (),
) -> list[str]:
    """SUMO's command line for the user's files and the run's trips.

    ``vtypes`` are the vehicle-type elements of the route files (XML text).
    """
    route_file = tmp / "vehicles.rou.xml"
    route_file.write_text(routes_xml(trips, vtypes, files.begin))
    adds = additional_files(files, tmp)
    opts = ["-n", str(files.net), "-r", str(route_file)]
    if adds:
        opts += ["-a", ",".join(adds)]
    opts += list(files.options)
    if "--time-to-teleport" not in files.options:
        opts += ["--time-to-teleport", repr(float(time_to_teleport))]
    opts += [
        "--begin",
        repr(float(files.begin)),
        "--step-length",
        repr(float(step_length)),
        "--seed",
        str(int(seed)),
        *QUIET_ARGS,
        *extra,
    ]
    return opts
