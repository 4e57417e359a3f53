"""A run described by plain values: what the CLI, the sweeps and the store share.

:class:`RunConfig` names the scenario, the three layers (by registry name),
the information source, the parameters and the seed. It is hashable and
serialisable (``to_dict``/``from_dict``), and :func:`v2i.resolve.run_config`
turns it into a :class:`~v2i.result.Result` (through :func:`v2i.resolve.resolve`,
which checks the names and the combination). Scenario, parameters and seed
fully determine a run.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from typing import Any

import attrs

from . import validate as v
from .convert import json_default
from .errors import ConfigError
from .params import V2IParams, reading_defaults
from .validate import checked_init

#: Defaults of a run description, shared by ``RunConfig``, ``Simulation``,
#: ``v2i run`` and ``v2i sweep`` (see docs/configuration.md).
DEFAULTS: dict[str, str] = {
    "scenario": "single-junction",
    "traffic": "ca",
    "comm": "statistical",
    "controller": "election",
    "protocol": "paper",
}


#: Settings added after stores were first written: left out of ``to_dict`` (and so of
#: the configuration key) when not given, so that existing stores resume.
_LATER_SETTINGS = ("grid_size", "sumocfg", "routes", "additional", "preset")


def _frozen_mapping(value: Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    if value is None:
        return ()
    rule = "params must be a mapping of parameter names to values (or NAME, VALUE pairs)"
    if isinstance(value, Mapping):
        items = list(value.items())
    elif isinstance(value, (list, tuple)) and all(isinstance(p, (list, tuple)) and len(p) == 2 for p in value):
        items = [tuple(p) for p in value]
    else:
        raise ConfigError(f"{rule}, got {value!r}")
    names = [k for k, _ in items]
    if len(set(map(str, names))) != len(names):
        raise ConfigError(f"{rule}, each name once, got {value!r}")
    return tuple(sorted(((str(k), val) for k, val in items), key=lambda kv: kv[0]))


def _check_equipped(inst, attr, value) -> None:
    if isinstance(value, tuple):
        return
    v.probability(inst, attr, value)


def _path(value):
    return os.fspath(value) if isinstance(value, os.PathLike) else value


def _files(value):
    """Route or additional files: None, or a tuple of paths (text may list several, comma-separated)."""
    if isinstance(value, (str, os.PathLike)):
        value = [value]
    if not isinstance(value, (list, tuple)) or not all(isinstance(x, (str, os.PathLike)) for x in value):
        return value  # not paths: the validator names the setting
    out = tuple(p.strip() for item in value for p in os.fspath(item).split(",") if p.strip())
    return out or None


def _check_path(inst, attr, value) -> None:
    if value is not None and not isinstance(value, str):
        raise ConfigError(f"{attr.name} must be the path of a file, got {value!r}")


def _check_files(inst, attr, value) -> None:
    if value is not None and not (isinstance(value, tuple) and all(isinstance(x, str) for x in value)):
        raise ConfigError(f"{attr.name} must be a path, comma-separated paths or a list of paths, got {value!r}")


def _defences(value):
    if value is None:
        return ()
    if isinstance(value, str):  # "auth,ratelimit" (or "auth+ratelimit", as a sweep's grid value)
        return tuple(s.strip() for s in value.replace("+", ",").split(",") if s.strip())
    if isinstance(value, (list, tuple)):
        return tuple(value)
    return value  # the resolver names what is wrong with it


def _equipped(value):
    if isinstance(value, (list, tuple, set, frozenset)):
        if not all(isinstance(j, str) and j for j in value):
            raise ConfigError(f"equipped_junctions must be a share in [0, 1] or junction ids (strings), got {value!r}")
        return tuple(sorted(value))
    return value


@checked_init
@attrs.frozen(kw_only=True)
class RunConfig:
    """One run, by name and value.

    Attributes
    ----------
    scenario : str
        ``"single-junction"``, ``"grid"`` (docs/scenarios.md), ``"net"``
        (``net_file``) or ``"sumo"`` (``sumocfg``, or ``net_file`` with ``routes``).
    traffic, comm, controller : str
        Registry names (``v2i.traffic.BACKENDS``, ``v2i.comm.BACKENDS``,
        ``v2i.control.CONTROLLERS``).
    protocol : str
        The V2I application protocol (``v2i.protocols.PROTOCOLS``: ``"paper"``,
        the default, or ``"bsm"``; docs/protocols.md).
    source : str or None
        Information source of the controller (None: the controller's default).
    demand : float or None
        veh/h per lane (single junction; None: the scenario's default).
    penetration : float
        Share of equipped vehicles, [0, 1].
    equipped_junctions : float or tuple of str
        Share of junctions with an RSU, or their ids.
    duration : float or None
        s (None: the scenario's default: 600 s single junction, 1800 s grid).
    step_length : float or None
        s, traffic step (None: the scenario's default, 1 s).
    seed : int
    params : tuple of (name, value)
        Overrides of :class:`~v2i.params.V2IParams` fields and of controller
        parameters (``--param NAME=VALUE``).
    net_file : str or None
        Path of a SUMO ``.net.xml`` for ``scenario="net"`` (the file as it
        is, with random trips from SUMO's ``randomTrips.py``) or ``"sumo"``.
    grid_size : str or None
        ``"ROWSxCOLS"`` of ``scenario="grid"`` (None: the paper's 4 x 4;
        docs/experiments.md, "Grids of any size").
    sumocfg : str or None
        Path of a SUMO ``.sumocfg`` for ``scenario="sumo"``: the user's own
        files, run as they are (docs/backends.md).
    routes, additional : tuple of str or None
        SUMO route and additional files for ``scenario="sumo"`` with
        ``net_file`` (text may list several, comma-separated).
    attack : str or None
        An attack on the election (``v2i.security.ATTACKS``; None: none;
        docs/security.md).
    defence : tuple of str
        The RSUs' defences (``v2i.security.DEFENCES``; ``"auth,ratelimit"``
        and ``"auth+ratelimit"`` are accepted; empty: none).
    preset : str or None
        A named set of traffic-backend settings (``v2i.presets.PRESETS``,
        ``"paper2016"``; None: none; docs/backends.md, "The paper's baseline").
    """

    scenario: str = attrs.field(default=DEFAULTS["scenario"], validator=v.name)
    traffic: str = attrs.field(default=DEFAULTS["traffic"], validator=v.name)
    comm: str = attrs.field(default=DEFAULTS["comm"], validator=v.name)
    controller: str = attrs.field(default=DEFAULTS["controller"], validator=v.name)
    protocol: str = attrs.field(default=DEFAULTS["protocol"], validator=v.name)
    source: str | None = None
    demand: float | None = attrs.field(default=None)
    penetration: float = attrs.field(default=0.5, validator=v.probability)
    equipped_junctions: float | tuple[str, ...] = attrs.field(
        default=1.0, converter=_equipped, validator=_check_equipped
    )
    duration: float | None = attrs.field(default=None)
    step_length: float | None = attrs.field(default=None)
    seed: int = attrs.field(default=0, validator=v.non_negative_int)
    params: tuple[tuple[str, Any], ...] = attrs.field(factory=tuple, converter=_frozen_mapping)
    net_file: str | None = attrs.field(default=None, converter=_path)
    grid_size: str | None = None
    sumocfg: str | None = attrs.field(default=None, converter=_path, validator=_check_path)
    routes: tuple[str, ...] | None = attrs.field(default=None, converter=_files, validator=_check_files)
    additional: tuple[str, ...] | None = attrs.field(default=None, converter=_files, validator=_check_files)
    attack: str | None = None
    defence: tuple[str, ...] = attrs.field(factory=tuple, converter=_defences)
    preset: str | None = None

    @demand.validator
    def _demand(self, attr, value) -> None:
        if value is not None:
            v.demand(self, attr, value)

    @duration.validator
    def _duration(self, attr, value) -> None:
        if value is not None:
            v.positive(self, attr, value)

    @step_length.validator
    def _step(self, attr, value) -> None:
        if value is not None:
            v.positive(self, attr, value)

    # -- views -----------------------------------------------------------------
    @property
    def param_dict(self) -> dict[str, Any]:
        """The ``params`` overrides as a plain dict (name -> value)."""
        return dict(self.params)

    def v2i_params(self) -> V2IParams:
        """The V2IParams of this run (overrides that are V2IParams fields)."""
        names = attrs.fields_dict(V2IParams)
        return V2IParams.from_dict({k: val for k, val in self.params if k in names})

    def to_dict(self) -> dict[str, Any]:
        """The TOML/JSON form of the run (inverse of :meth:`from_dict`)."""
        d = attrs.asdict(self, recurse=False)
        for name in _LATER_SETTINGS:
            if d[name] is None:  # absent, as before the setting existed: keys and stored rows unchanged
                d.pop(name)
            elif isinstance(d[name], tuple):
                d[name] = list(d[name])
        if d["attack"] is None:
            d.pop("attack")
        if d["defence"] == ():
            d.pop("defence")
        else:
            d["defence"] = list(d["defence"])
        d["params"] = dict(self.params)
        d["equipped_junctions"] = (
            list(self.equipped_junctions) if isinstance(self.equipped_junctions, tuple) else self.equipped_junctions
        )
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunConfig:
        """The run described by ``d``; ConfigError naming an unknown key (with the closest one)."""
        fields = attrs.fields_dict(cls)
        unknown = sorted(set(d) - set(fields))
        if unknown:
            import difflib

            hints = [
                f"{u!r}" + (f" (did you mean {m[0]!r}?)" if (m := difflib.get_close_matches(u, fields, 1)) else "")
                for u in unknown
            ]
            raise ConfigError(f"unknown run setting(s): {', '.join(hints)}")
        return cls(**d)

    def key(self) -> str:
        """Hash of everything but the seed (identifies a configuration), hex."""
        d = self.to_dict()
        d.pop("seed")
        # Stores written before the protocol was a setting hold paper runs under
        # the key without it: the default protocol keeps that key.
        if d["protocol"] == DEFAULTS["protocol"]:
            d.pop("protocol")
        # Likewise the election's readings: today's reading, given or not, is
        # the configuration every store written before them holds.
        today = reading_defaults()
        d["params"] = {k: val for k, val in d["params"].items() if today.get(k, None) != val}
        blob = json.dumps(d, sort_keys=True, default=json_default)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]
