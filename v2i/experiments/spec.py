"""An experiment: a base run x a grid of parameter values x seeds (x controllers).

:class:`Experiment` is the one description a sweep runs, a store records and
the tables read back. It has a TOML form (:meth:`Experiment.from_toml`)::

    name = "penetration-sweep"
    seeds = 5                         # 0..4; or an explicit list [3, 7, 11]
    controllers = ["election", "fixed"]   # optional: one more grid axis

    [base]                            # any RunConfig field but seed
    scenario = "single-junction"
    traffic = "ca"
    comm = "ideal"
    duration = 120

    [base.params]                     # V2IParams overrides (--param NAME=VALUE)
    d_min = 100.0

    [grid]                            # axes of the cartesian product, in order
    penetration = [0.0, 0.2, 0.5, 0.8]
    demand = [300, 600]

    [[include]]                       # extra points outside the product
    penetration = 0.0
    controller = "fixed"

A grid axis or an ``include`` entry names a :class:`~v2i.config.RunConfig`
field (``penetration``, ``equipped_junctions``, ``demand``, ``controller``...)
or a :class:`~v2i.params.V2IParams` field (``d_min``, ``alpha``...), which goes
into the run's ``params``. :meth:`Experiment.check` builds every run and its
parameters and resolves every registry name before anything runs, so a typo
fails in a second, not after an hour of runs.
"""

from __future__ import annotations

import difflib
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import attrs

from .. import validate as v
from ..config import RunConfig
from ..convert import field_types, from_text
from ..errors import ConfigError, UnknownBackend
from ..faults import PARAMS as FAULT_PARAMS
from ..options import PREFIXES as OPTION_PREFIXES
from ..params import V2IParams, coerce

#: RunConfig fields a grid axis may sweep (the seed has its own axis: ``seeds``).
RUN_AXES = tuple(n for n in attrs.fields_dict(RunConfig) if n not in ("seed", "params"))
#: V2IParams fields a grid axis may sweep (they go into ``RunConfig.params``).
PARAM_AXES = tuple(attrs.fields_dict(V2IParams))
#: Faults a grid axis may sweep (into ``RunConfig.params`` too; docs/faults.md).
FAULT_AXES = tuple(FAULT_PARAMS)


def is_option(name: str) -> bool:
    """Whether ``name`` is a backend's, the attack's or a defence's option (``traffic.X``, ``comm.X``, ...).

    Such options go into ``RunConfig.params`` as they are given: what they
    mean depends on each configuration's backend (``traffic.process`` is
    SUMO's, not the automaton's), so :func:`check_config` checks them, run
    by run, as :func:`v2i.resolve.resolve` does.
    """
    head, dot, rest = name.partition(".")
    return bool(dot and rest) and head in OPTION_PREFIXES


#: RunConfig fields whose type is a number (float, or float | None): an integer there is a float.
_FLOAT_FIELDS = tuple(n for n, kind in field_types(RunConfig).items() if kind in (float, float | None))
_TOML_KEYS = ("name", "seeds", "controllers", "base", "grid", "include", "description")


def coerce_value(name: str, value: Any) -> Any:
    """Convert ``value`` (a string from the command line, or a TOML value) for axis ``name``.

    Raises
    ------
    ConfigError
        ``name`` is neither a RunConfig nor a V2IParams field (with the closest
        name), or the text is not a value of the field's type.
    """
    if name in RUN_AXES:
        if isinstance(value, list):  # a TOML array: junction ids, route files
            value = tuple(value)
        # Text is converted to the field's declared type; ids of equipped junctions are joined by '+' (J0+J5).
        value = from_text(RunConfig, name, value, sep="+")
        if isinstance(value, int) and not isinstance(value, bool) and name in _FLOAT_FIELDS:
            return float(value)  # 300 and 300.0 are one configuration (one key in the store)
        return value
    if name in PARAM_AXES:
        return coerce(V2IParams, name, value)
    if name in FAULT_AXES:
        return value  # checked with the run's scenario by the resolver (v2i.faults)
    if is_option(name):
        return value  # checked with the run's backends by the resolver (is_option)
    cls = _controller_param(name)
    if cls is not None:
        return coerce(cls, name, value)
    raise unknown_parameter(name)


def unknown_parameter(name: str) -> ConfigError:
    """ConfigError for a name that is no run setting nor parameter, with the closest one."""
    if name in ("seed", "seeds"):
        return ConfigError("the seed is not a grid axis: give the number of seeds (--seeds N / seeds = N)")
    if name == "params":
        return ConfigError("'params' is not a grid axis: sweep a parameter by its own name (e.g. d_min)")
    known = list(RUN_AXES) + list(PARAM_AXES) + list(FAULT_AXES)
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return ConfigError(
        f"unknown parameter {name!r} (not a run setting, a V2IParams field, a controller parameter nor an "
        f"option {'/'.join(OPTION_PREFIXES)}.NAME){hint}"
    )


def parse_assignment(text: str, flag: str = "--grid") -> tuple[str, list[str]]:
    """``NAME=V1,V2,...`` -> ``(NAME, [V1, V2, ...])`` (values still strings)."""
    name, sep, values = text.partition("=")
    name = name.strip().replace("-", "_")
    if not sep or not name:
        raise ConfigError(f"{flag} expects NAME=V1,V2,..., got {text!r}")
    items = [s.strip() for s in values.split(",")] if values.strip() else []
    if any(not s for s in items):
        raise ConfigError(f"{flag} {name}: empty value in {values!r}")
    return name, items


def _grid(value: Mapping[str, Sequence[Any]] | Iterable[tuple[str, Sequence[Any]]] | None):
    if value is None:
        return ()
    if isinstance(value, Mapping):
        items = list(value.items())
    elif isinstance(value, (list, tuple)) and all(isinstance(p, (list, tuple)) and len(p) == 2 for p in value):
        items = list(value)
    else:
        raise ConfigError(f"grid must be a table of NAME = [values] (or NAME, values pairs), got {value!r}")
    out = []
    for name, values in items:
        if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise ConfigError(f"grid axis {name!r} must be a list of values, got {values!r}")
        out.append((str(name), tuple(coerce_value(str(name), x) for x in values)))
    return tuple(out)


def _seeds(value: int | Iterable[int]) -> tuple[int, ...]:
    if isinstance(value, bool):
        raise ConfigError(f"seeds must be a number of seeds or a list of seeds, got {value!r}")
    if isinstance(value, int):
        v.check("seeds", value, v.positive_int)
        return tuple(range(value))
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ConfigError(f"seeds must be a number of seeds or a list of seeds, got {value!r}")
    seeds = tuple(value)
    for s in seeds:
        v.check("seed", s, v.non_negative_int)
    return seeds


def _include(value: Iterable[Mapping[str, Any]] | None):
    if value is None or (isinstance(value, (list, tuple)) and not value):
        return ()
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"include must be a list of tables of NAME = VALUE, got {value!r}")
    out = []
    for i, point in enumerate(value):
        if not isinstance(point, Mapping):
            raise ConfigError(f"include[{i}] must be a table of NAME = VALUE, got {point!r}")
        out.append(tuple((str(k), coerce_value(str(k), x)) for k, x in point.items()))
    return tuple(out)


def _names(value: Iterable[str] | None) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ConfigError(f"controllers must be a list of controller names, got {value!r}")
    out = tuple(value)
    for name in out:
        v.check("controllers", name, v.name)
    return out


def _label(inst, attr, value) -> None:
    if not isinstance(value, str):
        raise ConfigError(f"name must be a text (the experiment's label), got {value!r}")


@attrs.frozen(kw_only=True)
class Experiment:
    """A base run, a grid of parameter values, extra points and seeds.

    Attributes
    ----------
    name : str
        Label stored with every row (``experiment`` column).
    base : RunConfig
        Values of everything not swept (its ``seed`` is ignored: see ``seeds``).
    grid : tuple of (name, values)
        Axes of the cartesian product, in order (a mapping is accepted). Names
        are RunConfig fields or V2IParams fields.
    seeds : tuple of int
        Seeds every configuration runs with (an int N means ``0..N-1``).
    controllers : tuple of str
        Shorthand for a ``controller`` grid axis (empty: the base's controller).
    include : tuple of points
        Extra configurations (overrides of ``base``) outside the product, e.g.
        the fixed-cycle baseline of the grid experiment; run with the same seeds.
    """

    name: str = attrs.field(default="experiment", validator=_label)
    base: RunConfig = attrs.field(factory=RunConfig)
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = attrs.field(factory=tuple, converter=_grid)
    seeds: tuple[int, ...] = attrs.field(default=(0,), converter=_seeds)
    controllers: tuple[str, ...] = attrs.field(factory=tuple, converter=_names)
    include: tuple[tuple[tuple[str, Any], ...], ...] = attrs.field(factory=tuple, converter=_include)

    @base.validator
    def _base(self, attr, value) -> None:
        if not isinstance(value, RunConfig):
            raise ConfigError(f"base must be a RunConfig, got {type(value).__name__}")

    def __attrs_post_init__(self) -> None:
        names = [n for n, _ in self.grid]
        for name, values in self.grid:
            if not values:
                raise ConfigError(f"grid axis {name!r} has no values (empty grid)")
            if len(set(map(_hashable, values))) != len(values):
                raise ConfigError(f"grid axis {name!r} repeats a value: {list(values)!r}")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ConfigError(f"grid axis {dup[0]!r} is given twice")
        if self.controllers and "controller" in names:
            raise ConfigError("give the controllers either as 'controllers' or as a 'controller' grid axis, not both")
        if not self.seeds:
            raise ConfigError("seeds is empty: give at least one seed")
        if len(set(self.seeds)) != len(self.seeds):
            raise ConfigError(f"seeds repeat a value: {list(self.seeds)!r}")

    # -- the runs --------------------------------------------------------------
    @property
    def axes(self) -> tuple[tuple[str, tuple[Any, ...]], ...]:
        """Grid axes with ``controllers`` folded in as a ``controller`` axis."""
        if self.controllers:
            return (*self.grid, ("controller", tuple(self.controllers)))
        return self.grid

    @property
    def swept(self) -> tuple[str, ...]:
        """Names that vary between configurations (grid axes, then include keys)."""
        names = [n for n, _ in self.axes]
        for point in self.include:
            names += [k for k, _ in point if k not in names]
        return tuple(names)

    def points(self) -> list[dict[str, Any]]:
        """Each configuration as its overrides of ``base``: the product, then ``include``."""
        axes = self.axes
        product = [dict(zip([n for n, _ in axes], combo)) for combo in itertools.product(*(vals for _, vals in axes))]
        return product + [dict(p) for p in self.include]

    def configs(self) -> list[RunConfig]:
        """One RunConfig per configuration (with the first seed), validated, no duplicates.

        Raises
        ------
        ConfigError
            A value breaks a rule (the message names the configuration), or two
            points give the same configuration.
        """
        out, seen = [], {}
        for point in self.points():
            cfg = _build(self.base, point, self.seeds[0])
            key = cfg.key()
            if key in seen:
                raise ConfigError(f"configurations {_describe(seen[key])} and {_describe(point)} are the same run")
            seen[key] = point
            out.append(cfg)
        return out

    def runs(self) -> list[RunConfig]:
        """Every run (configuration x seed), seed-major: a partial sweep covers every configuration."""
        configs = self.configs()
        return [attrs.evolve(c, seed=s) for s in self.seeds for c in configs]

    def check(self) -> list[RunConfig]:
        """Build and check every run before the first one starts; return them.

        Checks every RunConfig and V2IParams validator, every parameter name and
        every registry name (traffic, comm, controller, information source).

        Raises
        ------
        ConfigError, UnknownBackend
            With a one-line message naming the parameter, value and rule.
        """
        configs = self.configs()
        for cfg in configs:
            check_config(cfg)
        return [attrs.evolve(c, seed=s) for s in self.seeds for c in configs]

    # -- file forms ------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The TOML/JSON form (inverse of :meth:`from_dict`)."""
        base = self.base.to_dict()
        base.pop("seed")
        params = base.pop("params")
        base = {k: val for k, val in base.items() if val is not None}
        if params:
            base["params"] = params
        d: dict[str, Any] = {"name": self.name, "seeds": list(self.seeds), "base": base}
        if self.grid:
            d["grid"] = {n: [_plain(x) for x in vals] for n, vals in self.grid}
        if self.controllers:
            d["controllers"] = list(self.controllers)
        if self.include:
            d["include"] = [{k: _plain(x) for k, x in p} for p in self.include]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, source: str = "experiment") -> Experiment:
        """Build from the TOML form; unknown keys fail with the closest valid one."""
        if not isinstance(d, Mapping):
            raise ConfigError(f"{source}: expected a table, got {type(d).__name__}")
        unknown = [k for k in d if k not in _TOML_KEYS]
        if unknown:
            close = difflib.get_close_matches(unknown[0], _TOML_KEYS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"{source}: unknown key {unknown[0]!r} (valid: {', '.join(_TOML_KEYS)}){hint}")
        if not isinstance(d.get("base", {}), Mapping):
            raise ConfigError(f"{source}: [base] must be a table")
        base = dict(d.get("base") or {})
        if "seed" in base:
            raise ConfigError(f"{source}: [base] must not set 'seed'; give seeds = N (or a list) at the top level")
        params = base.pop("params", {}) or {}
        if not isinstance(params, Mapping):
            raise ConfigError(f"{source}: [base.params] must be a table")
        fields = {n: coerce_value(n, x) if n in RUN_AXES else x for n, x in base.items()}
        unknown_base = [n for n in fields if n not in RUN_AXES]
        if unknown_base:
            raise unknown_parameter(unknown_base[0])
        params = {n: coerce_value(n, x) for n, x in params.items()}
        grid = d.get("grid", None)
        if grid is not None and not isinstance(grid, Mapping):
            raise ConfigError(f"{source}: [grid] must be a table of NAME = [values]")
        if grid is not None and not grid and not d.get("include") and not d.get("controllers"):
            raise ConfigError(f"{source}: [grid] is empty: give at least one axis, e.g. penetration = [0.0, 0.5]")
        include = d.get("include")
        if include is not None and not isinstance(include, list):
            raise ConfigError(f"{source}: include must be an array of tables ([[include]])")
        controllers = d.get("controllers", ())
        if isinstance(controllers, str) or not isinstance(controllers, (list, tuple)):
            raise ConfigError(f"{source}: controllers must be a list of names, got {controllers!r}")
        return cls(
            name=str(d.get("name", Path(source).stem if source != "experiment" else "experiment")),
            base=RunConfig(**fields, params=params),
            grid=grid or (),
            seeds=d.get("seeds", 1),
            controllers=controllers,
            include=include or (),
        )

    @classmethod
    def from_toml(cls, path: str | Path) -> Experiment:
        """Read an experiment file (see the module docstring for the layout).

        Raises
        ------
        ConfigError
            The file is missing, is not valid TOML (line and column given), or
            holds an unknown key or a bad value.
        """
        path = Path(path)
        try:
            import tomllib
        except ImportError:  # Python 3.10
            import tomli as tomllib
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as e:
            raise ConfigError(f"cannot read experiment file {str(path)!r}: {e.strerror or e}") from e
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"{path}: invalid TOML: {e}") from e
        return cls.from_dict(data, source=str(path))


def _build(base: RunConfig, point: Mapping[str, Any], seed: int) -> RunConfig:
    """``base`` with ``point``'s overrides (RunConfig fields, or V2IParams fields into params)."""
    fields: dict[str, Any] = {}
    params = dict(base.params)
    for name, value in point.items():
        if name in RUN_AXES:
            fields[name] = value
        elif name in PARAM_AXES or name in FAULT_AXES or is_option(name) or _controller_param(name) is not None:
            params[name] = value
        else:
            raise unknown_parameter(name)
    try:
        return attrs.evolve(base, **fields, params=params, seed=seed)
    except ConfigError as e:
        raise ConfigError(f"{e} (configuration {_describe(point)})" if point else str(e)) from e


def check_config(cfg: RunConfig) -> None:
    """Check ``cfg`` exactly as a run of it would (:func:`v2i.resolve.resolve`), without running it.

    Raises
    ------
    UnknownBackend
        Unknown scenario, traffic backend, comm backend, controller or source
        (closest name given).
    IncompatibleBackends
        The controller cannot read the information source, or needs what the
        traffic backend does not offer.
    ConfigError
        Unknown parameter name, a parameter value that breaks a rule, or a
        scenario setting the scenario refuses.
    """
    from ..resolve import resolve

    try:
        resolve(cfg)
    except ConfigError as e:
        if not cfg.params:
            raise
        over = ", ".join(f"{k}={val}" for k, val in cfg.params)
        raise ConfigError(f"{e} (parameters: {over})") from e


def _controller_param(name: str):
    """The attrs parameter class of a registered controller that has a field ``name``, or None."""
    from .. import control

    for factory in control.CONTROLLERS.values():  # loads the plug-ins first
        cls = getattr(factory, "Params", None)
        if cls is not None and attrs.has(cls) and name in attrs.fields_dict(cls):
            return cls
    return None


def _hashable(x: Any) -> Any:
    return tuple(x) if isinstance(x, list) else x


def _plain(x: Any) -> Any:
    return list(x) if isinstance(x, tuple) else x


def _describe(point: Mapping[str, Any]) -> str:
    if not point:
        return "base"
    return ", ".join(f"{k}={_fmt(val)}" for k, val in point.items())


def _fmt(x: Any) -> str:
    if isinstance(x, float) and not math.isinf(x) and x == int(x):
        return f"{x:g}"
    if isinstance(x, tuple):
        return "+".join(map(str, x))
    return str(x)


__all__ = [
    "Experiment",
    "PARAM_AXES",
    "RUN_AXES",
    "UnknownBackend",
    "check_config",
    "coerce_value",
    "parse_assignment",
    "unknown_parameter",
]
