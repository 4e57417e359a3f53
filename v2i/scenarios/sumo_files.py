"""A SUMO user's files: the ``.sumocfg``, or a net with route and additional files.

:func:`read_sumocfg` reads a SUMO configuration file the way SUMO does
(``<configuration>`` with sections whose elements carry ``value``; file lists
separated by commas or spaces, relative to the configuration's directory)
and returns :class:`SumoFiles`. Every file named must exist: a missing one is
a :class:`~v2i.errors.ConfigError` naming the configuration, the option and
the file, before any run starts.

Options of the configuration other than the files, the time window and
outputs are handed to SUMO as they are (``SumoFiles.options``); outputs
(``*-output``, log files) and options of the GUI (``gui-settings-file``,
``game``, ``osg-view``, ...) are left out: v2i measures its own indicators,
and nothing is written next to the user's files.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import attrs

from ..errors import ConfigError

#: Options of the GUI or of interactive use that the command-line SUMO (and
#: libsumo) refuses or that have no meaning in a batch run.
GUI_OPTIONS = frozenset(
    {
        "gui-settings-file",
        "game",
        "game.mode",
        "demo",
        "osg-view",
        "start",
        "quit-on-end",
        "window-size",
        "window-pos",
        "delay",
        "breakpoints",
        "registry-viewport",
        "tracker-interval",
        "gui-testing",
        "gui-testing-debug",
        "gui-testing.setting-output",
        "3d",
        "alternative-net-file",
        "selection-file",
        "edgedata-files",
        "edgerelation-files",
        "tazrelation-files",
        "edgedata-attribute",
        "disable-textures",
        "dpi",
        "input-file",
    }
)
#: Options v2i sets itself (files, time window, seed, step) or that only print.
OWN_OPTIONS = frozenset(
    {
        "net-file",
        "route-files",
        "additional-files",
        "begin",
        "end",
        "configuration-file",
        "seed",
        "random",
        "verbose",
        "print-options",
        "help",
        "version",
        "save-configuration",
        "save-template",
        "save-schema",
        "save-commented",
        "output-prefix",
        "precision",
        "human-readable-time",
        "xml-validation",
        "xml-validation.net",
        "xml-validation.routes",
        "no-step-log",
        "step-log.period",
        "duration-log.disable",
        "duration-log.statistics",
        "no-warnings",
        "step-length",
    }
)


def _is_output(name: str) -> bool:
    return "output" in name or name.endswith("-log") or name in {"log", "message-log", "error-log"}


@attrs.frozen(kw_only=True)
class SumoFiles:
    """The user's SUMO files, as SUMO would load them.

    Attributes
    ----------
    net : Path
        The ``.net.xml`` (optionally gzipped).
    routes : tuple of Path
        Route files (vehicles, trips, flows, routes, vehicle types).
    additional : tuple of Path
        Additional files (traffic-light programs, detectors, vehicle types,
        and sometimes demand).
    config : Path or None
        The ``.sumocfg`` they come from.
    begin : float
        s, SUMO time at which the run starts (v2i's time 0).
    end : float or None
        s, SUMO end time of the configuration (None: not given).
    step_length : float or None
        s, the configuration's step length.
    options : tuple of str
        Further SUMO options of the configuration, as ``--name value`` pairs.
    """

    net: Path = attrs.field(converter=Path)
    routes: tuple[Path, ...] = attrs.field(default=(), converter=lambda xs: tuple(Path(x) for x in xs))
    additional: tuple[Path, ...] = attrs.field(default=(), converter=lambda xs: tuple(Path(x) for x in xs))
    config: Path | None = None
    begin: float = 0.0
    end: float | None = None
    step_length: float | None = None
    options: tuple[str, ...] = ()

    def demand_files(self) -> tuple[Path, ...]:
        """Files that may hold demand, in SUMO's loading order (additional first)."""
        return (*self.additional, *self.routes)


def sumo_time(text: str, where: str) -> float:
    """A SUMO time value: seconds, or ``[[D:]H:]M:S``."""
    t = text.strip()
    try:
        if ":" in t:
            parts = [float(p) for p in t.split(":")]
            sec = 0.0
            for p in parts:
                sec = sec * 60 + p
            if len(parts) == 4:  # D:H:M:S
                sec = ((parts[0] * 24 + parts[1]) * 60 + parts[2]) * 60 + parts[3]
            return sec
        return float(t)
    except ValueError:
        raise ConfigError(f"{where}: not a time: {text!r}") from None


def _split(value: str) -> list[str]:
    return [x for x in re.split(r"[,\s]+", value.strip()) if x]


def _existing(path: Path, where: str) -> Path:
    if not path.is_file():
        raise ConfigError(f"{where}: no such file {str(path)!r}")
    return path


def files_from_paths(net, routes=(), additional=(), *, where: str = "") -> SumoFiles:
    """:class:`SumoFiles` from a net and optional route and additional files (each must exist)."""
    pre = f"{where}: " if where else ""
    net = _existing(Path(net), f"{pre}net_file")
    routes = tuple(_existing(Path(r), f"{pre}routes") for r in _as_list(routes))
    additional = tuple(_existing(Path(a), f"{pre}additional") for a in _as_list(additional))
    return SumoFiles(net=net, routes=routes, additional=additional)


def _as_list(value) -> list[str]:
    if value is None:
        return []
    if isinstance(value, (str, os.PathLike)):
        return _split(str(value))
    return [str(v) for v in value]


def read_sumocfg(path: str | os.PathLike) -> SumoFiles:
    """Read a ``.sumocfg`` (see the module docstring).

    Raises
    ------
    ConfigError
        The file is missing or not a SUMO configuration, it names no net, or
        a file it names does not exist; the message names the configuration
        file, the option and the missing file.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"sumocfg: no such file {str(path)!r}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ConfigError(f"{path}: not a readable SUMO configuration ({e})") from e
    if root.tag not in ("configuration", "sumoConfiguration"):
        raise ConfigError(f"{path}: not a SUMO configuration (root element <{root.tag}>, expected <configuration>)")
    base = path.parent
    values: dict[str, str] = {}
    for section in root:
        items = [section] if section.get("value") is not None else list(section)
        for el in items:
            if el.get("value") is not None:
                values[el.tag] = el.get("value")
    if "net-file" not in values:
        raise ConfigError(f"{path}: the configuration names no <net-file>")

    def files(option: str) -> tuple[Path, ...]:
        out = []
        for name in _split(values.get(option, "")):
            p = Path(name) if os.path.isabs(name) else base / name
            out.append(_existing(p, f"{path}: <{option}>"))
        return tuple(out)

    net = files("net-file")
    options: list[str] = []
    for name, value in values.items():
        if name in OWN_OPTIONS or name in GUI_OPTIONS or _is_output(name):
            continue
        options += [f"--{name}", value]
    return SumoFiles(
        net=net[0],
        routes=files("route-files"),
        additional=files("additional-files"),
        config=path,
        begin=sumo_time(values["begin"], f"{path}: <begin>") if "begin" in values else 0.0,
        end=sumo_time(values["end"], f"{path}: <end>") if "end" in values else None,
        step_length=float(values["step-length"]) if "step-length" in values else None,
        options=tuple(options),
    )
