"""One run description -> checked, constructed parts.

:func:`resolve` is the one place where a run is checked and built. Every
entry point goes through it: :class:`~v2i.simulation.Simulation` (Python
keywords), ``v2i run`` (flags, as a :class:`~v2i.config.RunConfig`),
``v2i sweep`` and :meth:`Experiment.check() <v2i.experiments.spec.Experiment.check>`
(TOML rows, as RunConfigs), so a configuration is accepted or refused the
same way, with the same message, whichever way it is given.

The checks, in order (the first that fails raises):

1. the type of every argument (a scenario name or a Scenario, a backend name
   or instance, a controller name or factory, a source name, a mapping of
   parameters...);
2. every registry name (scenario, traffic, comm, controller, source), with
   the closest valid name;
3. the parameters: V2IParams fields, controller parameters (the fields of
   the controller's ``Params``), ``traffic.X`` / ``comm.X[.FIELD]`` backend
   options, each name checked and text converted to the field's type; a
   preset (:mod:`v2i.presets`) gives defaults of the ``traffic.X`` options;
4. the combination: the controller reads the source, and the traffic
   backend offers what the controller and the source need;
5. the scenario (built from the run settings: a setting that does not apply
   to the scenario is refused), its time grid (the duration is a whole
   number of traffic steps) and the faults (``rsu_outage``, ...: their
   junctions exist, their windows lie within the run; docs/faults.md);
6. the backends, constructed with their options;
7. the trace path, writable before anything runs.

See docs/configuration.md.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import attrs

from . import comm as comm_mod
from . import control as control_mod
from . import protocols as protocols_mod
from . import scenarios as scenarios_mod
from . import traffic as traffic_mod
from . import validate as v
from .config import DEFAULTS, RunConfig
from .control.sources import SOURCES
from .errors import ConfigError, IncompatibleBackends
from .faults import Faults
from .options import PREFIXES, backend_kwargs, split
from .params import READINGS, V2IParams, coerce
from .presets import check_preset, preset_traffic_params
from .scenario import Scenario

#: Relative tolerance on "the duration is a whole number of steps" (float rounding of e.g. 0.1 s steps).
_STEPS_TOL = 1e-9


@attrs.frozen(kw_only=True)
class Parts:
    """The checked, constructed parts of one run (what :class:`Simulation` composes).

    Attributes
    ----------
    scenario : Scenario
    traffic : TrafficBackend
        A fresh (unloaded) instance, or the one given.
    comm : CommBackend
    protocol : V2IProtocol
        The V2I application protocol, fresh (unattached) or the one given.
    controller : callable
        The controller factory, ``factory(junction, params, **controller_options)``.
    controller_name : str
    source : str
        Information source the controller reads.
    params : V2IParams
    controller_options : dict
        Checked and converted keyword parameters of the controller.
    seed : int
    trace : path, text file or None
    faults : Faults or None
        The faults injected into the run (:mod:`v2i.faults`; None: none).
    security : SecuritySpec
        The attack and the defences (docs/security.md); inactive by default.
    preset : str or None
        The preset of the run (:mod:`v2i.presets`; None: none).
    """

    scenario: Scenario
    traffic: Any
    comm: Any
    controller: Callable[..., Any]
    controller_name: str
    source: str
    params: V2IParams
    controller_options: dict[str, Any]
    seed: int
    trace: Any = None
    protocol: Any = None
    faults: Faults | None = None
    security: Any = None
    preset: str | None = None


def resolve(run: RunConfig | Mapping[str, Any] | None = None, /, **keywords: Any) -> Parts:
    """Check a run description and build its parts.

    Parameters
    ----------
    run : RunConfig or mapping, optional
        A run by name and value (CLI flags and TOML rows come as a RunConfig);
        ``keywords`` override its fields.
    scenario : Scenario or str
        A Scenario, or a registered scenario name (``v2i.scenarios.SCENARIOS``)
        built from the run settings ``demand``, ``penetration``,
        ``equipped_junctions``, ``duration``, ``step_length``, ``net_file``,
        ``grid_size``, ``sumocfg``, ``routes``, ``additional``
        (``v2i.scenarios.SETTINGS``; None: the scenario's default; a setting
        that does not apply to the scenario is refused).
    traffic, comm : str or instance
        Registry name (``v2i.traffic.BACKENDS``, ``v2i.comm.BACKENDS``) or a
        backend instance; ``traffic_options`` / ``comm_options`` are the
        constructor arguments of a named backend.
    protocol : str or instance
        The V2I application protocol: registry name (``v2i.protocols.PROTOCOLS``,
        default ``"paper"``) or an instance; ``protocol_options`` (or
        ``protocol.X`` params) are the constructor arguments of a named one.
    controller : str or callable
        Registry name (``v2i.control.CONTROLLERS``) or a factory
        ``factory(junction, params, **options)``.
    source : str, optional
        Information source (``v2i.control.sources.SOURCES``; None: the
        controller's default).
    params : V2IParams or mapping, optional
        A mapping may mix V2IParams fields, controller parameters,
        ``traffic.X`` / ``comm.X[.FIELD]`` backend options (``--param``) and
        faults (``rsu_outage``, ``radio_blackout``, ``disconnect``,
        ``malformed``; docs/faults.md).
    controller_options : mapping, optional
        Controller parameters.
    seed : int
    trace : path or text file, optional
    attack : str, optional
        An attack on the election (``v2i.security.ATTACKS``); ``attack.X``
        params set its :class:`~v2i.security.AttackParams`.
    defence : str or list of str, optional
        The RSUs' defences (``v2i.security.DEFENCES``); ``defence.X`` params
        set their :class:`~v2i.security.DefenceParams`.
    preset : str, optional
        A named set of traffic-backend settings (``v2i.presets.PRESETS``,
        e.g. ``"paper2016"``): its ``traffic.X`` values are the run's
        defaults, and ``traffic.X`` params or ``traffic_options`` given
        explicitly win.

    Returns
    -------
    Parts

    Raises
    ------
    ConfigError
        A value of the wrong type or out of its range, an unknown parameter,
        a setting that does not apply, an unwritable trace path.
    UnknownBackend
        An unknown registry name (with the closest valid one).
    IncompatibleBackends
        The controller cannot read the source, or the traffic backend lacks a
        capability the controller or the source needs.
    """
    d = _description(run, keywords)
    return _resolve(**d)


def check(run: RunConfig | Mapping[str, Any] | None = None, /, **keywords: Any) -> Parts:
    """Resolve a run without keeping it: the verdict :class:`Simulation` would give (alias of :func:`resolve`)."""
    return resolve(run, **keywords)


_KEYWORDS = (
    "scenario",
    "traffic",
    "comm",
    "protocol",
    "controller",
    "source",
    "params",
    "seed",
    "controller_options",
    "traffic_options",
    "comm_options",
    "protocol_options",
    "trace",
    "attack",
    "defence",
    "preset",
    *scenarios_mod.SETTINGS,
)


def _description(run: Any, keywords: Mapping[str, Any]) -> dict[str, Any]:
    if run is None:
        d: dict[str, Any] = {}
    elif isinstance(run, RunConfig):
        d = attrs.asdict(run, recurse=False)
        d["params"] = dict(run.params)
    elif isinstance(run, Mapping):
        d = dict(run)
    else:
        raise ConfigError(f"a run description must be a RunConfig or a mapping, got {type(run).__name__}")
    d.update(keywords)
    unknown = [k for k in d if k not in _KEYWORDS]
    if unknown:
        raise ConfigError(
            f"unknown run setting {unknown[0]!r} (valid: {', '.join(_KEYWORDS)}){v.did_you_mean(unknown[0], _KEYWORDS)}"
        )
    return d


def _is_instance_of(obj: Any, methods: tuple[str, ...]) -> bool:
    return all(callable(getattr(obj, m, None)) for m in methods)


_TRAFFIC_METHODS = ("load", "step", "vehicles", "set_signal", "counts", "close")
_COMM_METHODS = ("attach", "advance", "stats")
_PROTOCOL_METHODS = (
    "attach",
    "observe",
    "tick",
    "receive",
    "elected",
    "take_requests",
    "known_vehicles",
    "synchronised",
    "table",
    "stats",
)


def _resolve(
    *,
    scenario: Any = None,
    traffic: Any = None,
    comm: Any = None,
    protocol: Any = None,
    controller: Any = None,
    source: Any = None,
    params: Any = None,
    seed: Any = 0,
    controller_options: Any = None,
    traffic_options: Any = None,
    comm_options: Any = None,
    protocol_options: Any = None,
    trace: Any = None,
    attack: Any = None,
    defence: Any = None,
    preset: Any = None,
    **settings: Any,
) -> Parts:
    scenario = DEFAULTS["scenario"] if scenario is None else scenario
    traffic = DEFAULTS["traffic"] if traffic is None else traffic
    comm = DEFAULTS["comm"] if comm is None else comm
    protocol = DEFAULTS["protocol"] if protocol is None else protocol
    controller = DEFAULTS["controller"] if controller is None else controller
    # 1. types ------------------------------------------------------------------
    if not isinstance(scenario, (str, Scenario)):
        raise ConfigError(
            f"scenario must be a Scenario or a scenario name ({', '.join(scenarios_mod.SCENARIOS)}), got {scenario!r}"
        )
    if not isinstance(traffic, str) and not _is_instance_of(traffic, _TRAFFIC_METHODS):
        raise ConfigError(
            f"traffic must be a traffic backend name ({', '.join(traffic_mod.BACKENDS)}) or a "
            f"TrafficBackend instance, got {traffic!r}"
        )
    if not isinstance(comm, str) and not _is_instance_of(comm, _COMM_METHODS):
        raise ConfigError(
            f"comm must be a comm backend name ({', '.join(comm_mod.BACKENDS)}) or a CommBackend instance, got {comm!r}"
        )
    if not isinstance(protocol, str) and not _is_instance_of(protocol, _PROTOCOL_METHODS):
        raise ConfigError(
            f"protocol must be a protocol name ({', '.join(protocols_mod.PROTOCOLS)}) or a "
            f"V2IProtocol instance, got {protocol!r}"
        )
    if not isinstance(controller, str) and not callable(controller):
        raise ConfigError(
            f"controller must be a controller name ({', '.join(control_mod.CONTROLLERS)}) or a "
            f"factory (junction, params, **options) -> Controller, got {controller!r}"
        )
    if source is not None and not isinstance(source, str):
        raise ConfigError(f"source must be an information source name ({', '.join(SOURCES)}) or None, got {source!r}")
    if params is not None and not isinstance(params, (V2IParams, Mapping, tuple, list)):
        raise ConfigError(
            f"params must be a V2IParams, a mapping of parameter names to values, or None, got {params!r}"
        )
    for name, value in (
        ("controller_options", controller_options),
        ("traffic_options", traffic_options),
        ("comm_options", comm_options),
        ("protocol_options", protocol_options),
    ):
        if value is not None and not isinstance(value, Mapping):
            raise ConfigError(f"{name} must be a mapping of names to values, got {value!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ConfigError(f"seed must be an integer >= 0, got {seed!r}")
    seed = int(seed)
    if isinstance(scenario, Scenario):
        given = sorted(k for k, val in settings.items() if val is not None)
        if given:
            raise ConfigError(
                f"{given[0]} applies to a scenario given by name; the Scenario given has its own "
                f"(use attrs.evolve(scenario, ...) or the scenario's function to change it)"
            )
    # 2. names ------------------------------------------------------------------
    builder = scenarios_mod.SCENARIOS.get(scenario) if isinstance(scenario, str) else None
    traffic_cls = traffic_mod.BACKENDS.get(traffic) if isinstance(traffic, str) else type(traffic)
    comm_cls = comm_mod.BACKENDS.get(comm) if isinstance(comm, str) else type(comm)
    protocol_cls = protocols_mod.PROTOCOLS.get(protocol) if isinstance(protocol, str) else type(protocol)
    if isinstance(controller, str):
        controller_name, factory = controller, control_mod.CONTROLLERS.get(controller)
    else:
        controller_name = getattr(controller, "name", None) or getattr(controller, "__name__", "custom")
        factory = controller
    source_name = source if source is not None else getattr(factory, "default_source", "v2i")
    info = SOURCES.get(source_name)
    # 3. parameters ---------------------------------------------------------------
    v2i_over, ctl_over, backend_over = _split_params(params)
    v2i_params = params if isinstance(params, V2IParams) else V2IParams.from_dict(v2i_over)
    ctl = dict(ctl_over)
    ctl.update(controller_options or {})
    ctl = _controller_options(controller_name, factory, ctl, from_params=bool(ctl_over))
    preset = check_preset(preset)
    if preset is not None and not isinstance(traffic, str):
        raise ConfigError(
            f"preset {preset!r} applies to a traffic backend given by name; the instance given was constructed already"
        )
    # The preset's values are defaults: traffic.X params and traffic_options given explicitly
    # win, a whole group (traffic_options={"vehicle_type": SumoVehicleType(...)}) over its fields.
    explicit = dict(backend_over["traffic"], **(traffic_options or {}))
    pre = preset_traffic_params(preset, traffic) if preset else {}
    t_opts = {k: x for k, x in pre.items() if k not in explicit and k.partition(".")[0] not in explicit}
    t_opts.update(explicit)
    c_opts = dict(backend_over["comm"], **(comm_options or {}))
    p_opts = dict(backend_over["protocol"], **(protocol_options or {}))
    for kind, opts, given in (("traffic", t_opts, traffic), ("comm", c_opts, comm), ("protocol", p_opts, protocol)):
        if opts and not isinstance(given, str):
            raise ConfigError(
                f"{kind} options ({', '.join(sorted(opts))}) apply to a {kind} backend given by name; "
                f"the instance given was constructed already"
            )
    t_kw = backend_kwargs("traffic", traffic, traffic_cls, t_opts) if isinstance(traffic, str) else {}
    c_kw = backend_kwargs("comm", comm, comm_cls, c_opts) if isinstance(comm, str) else {}
    p_kw = backend_kwargs("protocol", protocol, protocol_cls, p_opts) if isinstance(protocol, str) else {}
    faults = Faults.parse(backend_over["fault"])
    security = _security(attack, defence, backend_over["attack"], backend_over["defence"])
    # 4. the combination ------------------------------------------------------------
    allowed = getattr(factory, "sources", None)
    if allowed is not None and source_name not in allowed:
        raise IncompatibleBackends(
            f"controller {controller_name!r} cannot read source {source_name!r} (it reads: {', '.join(sorted(allowed))})"
        )
    traffic_label = traffic if isinstance(traffic, str) else getattr(traffic, "name", type(traffic).__name__)
    needs = set(getattr(factory, "needs_traffic", ())) | set(info.needs)
    have = set(getattr(traffic if not isinstance(traffic, str) else traffic_cls, "capabilities", ()))
    missing = needs - have
    if missing:
        raise IncompatibleBackends(
            f"controller {controller_name!r} with source {source_name!r} needs {sorted(missing)} "
            f"that traffic backend {traffic_label!r} does not offer"
        )
    # 5. the scenario ----------------------------------------------------------------
    sc = builder(scenario, settings) if builder is not None else scenario
    check_time_grid(sc.duration, sc.step_length)
    faults.check([j.id for j in sc.network.junctions], sc.duration)
    # 6. the backends ---------------------------------------------------------------
    traffic_obj = traffic_cls(**t_kw) if isinstance(traffic, str) else traffic
    comm_obj = comm_cls(**c_kw) if isinstance(comm, str) else comm
    protocol_obj = protocol_cls(**p_kw) if isinstance(protocol, str) else protocol
    # 7. outputs ----------------------------------------------------------------------
    if isinstance(trace, (str, os.PathLike)):
        check_output_path(trace, "trace")
    elif trace is not None and not callable(getattr(trace, "write", None)):
        raise ConfigError(f"trace must be a path or a text file open for writing, got {trace!r}")
    return Parts(
        scenario=sc,
        traffic=traffic_obj,
        comm=comm_obj,
        controller=factory,
        controller_name=controller_name,
        source=source_name,
        params=v2i_params,
        controller_options=ctl,
        seed=seed,
        trace=trace,
        protocol=protocol_obj,
        faults=faults if faults.any else None,
        security=security,
        preset=preset,
    )


def _security(attack: Any, defence: Any, attack_opts: dict[str, Any], defence_opts: dict[str, Any]):
    """The checked attack and defences, with their ``attack.X`` / ``defence.X`` parameters."""
    from .security import AttackParams, DefenceParams, SecuritySpec, check_attack, parse_defences

    name = check_attack(attack)
    names = parse_defences(defence)
    if attack_opts and name is None:
        raise ConfigError(f"attack.{sorted(attack_opts)[0]} applies to a run with an attack (--attack NAME)")
    if defence_opts and not names:
        raise ConfigError(f"defence.{sorted(defence_opts)[0]} applies to a run with a defence (--defence NAME[,NAME])")
    ap = _prefixed("attack", AttackParams, attack_opts)
    dp = _prefixed("defence", DefenceParams, defence_opts)
    return SecuritySpec(attack=name, defences=names, attack_params=ap, defence_params=dp)


def _prefixed(prefix: str, cls: type, opts: dict[str, Any]) -> Any:
    """``cls(**opts)``, each name checked and converted, errors naming ``prefix.NAME``."""
    fields = attrs.fields_dict(cls)
    for k in opts:
        if k not in fields:
            close = v.did_you_mean(k, fields, quote=False)
            hint = f"; did you mean {prefix}.{close}?" if close else ""
            raise ConfigError(
                f"unknown parameter {prefix}.{k} (valid: {', '.join(f'{prefix}.{f}' for f in fields)}){hint}"
            )
    try:
        return cls(**{k: coerce(cls, k, val) for k, val in opts.items()})
    except ConfigError as e:
        msg = str(e)
        head = msg.split(" ", 1)[0]
        raise ConfigError(f"{prefix}.{msg}" if head in fields else msg) from e


def _split_params(params: Any) -> tuple[dict[str, Any], dict[str, Any], dict[str, dict[str, Any]]]:
    if params is None or isinstance(params, V2IParams):
        return {}, {}, {p: {} for p in (*PREFIXES, "fault")}
    items = params.items() if isinstance(params, Mapping) else params
    pairs = []
    for item in items:
        if not (isinstance(item, (tuple, list)) and len(item) == 2 and isinstance(item[0], str)):
            raise ConfigError(f"params must map parameter names (strings) to values, got item {item!r}")
        pairs.append(tuple(item))
    return split(pairs)


def _controller_options(name: str, factory: Any, options: dict[str, Any], *, from_params: bool) -> dict[str, Any]:
    """Check and convert the controller's parameters (names against its ``Params`` class)."""
    if not options:
        return {}
    params_cls = getattr(factory, "Params", None)
    if params_cls is not None and attrs.has(params_cls):
        return {k: coerce(params_cls, k, val) for k, val in options.items()}
    if from_params:
        bad = sorted(options)[0]
        raise ConfigError(
            f"unknown parameter {bad!r} (not a V2IParams field, and controller {name!r} takes none)"
            f"{v.did_you_mean(bad, attrs.fields_dict(V2IParams))}"
        )
    return dict(options)  # a factory of the user's own, without a Params class: its own signature judges


def variant_params(variant: str | Mapping[str, Any] | None) -> dict[str, str]:
    """The parameters of a variant of the election's readings (docs/model.md, "Readings of the algorithm").

    Parameters
    ----------
    variant : str, mapping or None
        ``"READING=VALUE"``, several joined with ``+``
        (``"priority_clock=restart+on_failure=program"``), ``"default"``
        (today's readings: no parameter), or a mapping reading -> value.

    Returns
    -------
    dict
        Reading -> value, to merge into a run's ``params``.

    Raises
    ------
    ConfigError
        Not a reading (with the closest name), a value the reading does not
        have, or a reading given twice.
    """
    if variant is None:
        return {}
    if isinstance(variant, Mapping):
        items = [(str(k), str(val)) for k, val in variant.items()]
    else:
        text = str(variant).strip()
        if text in ("", "default"):
            return {}
        items = []
        for part in text.split("+"):
            name, sep, value = part.partition("=")
            if not sep or not name.strip() or not value.strip():
                raise ConfigError(f"variant expects READING=VALUE[+READING=VALUE...] or 'default', got {text!r}")
            items.append((name.strip(), value.strip()))
    out: dict[str, str] = {}
    for name, value in items:
        if name not in READINGS:
            raise ConfigError(
                f"unknown reading {name!r} in variant (readings: {', '.join(READINGS)}){v.did_you_mean(name, READINGS)}"
            )
        if value not in READINGS[name]:
            raise ConfigError(f"reading {name} must be one of {', '.join(map(repr, READINGS[name]))}, got {value!r}")
        if name in out and out[name] != value:
            raise ConfigError(f"reading {name} given twice in variant ({out[name]!r} and {value!r})")
        out[name] = value
    return out


def check_time_grid(duration: float, step_length: float) -> None:
    """Refuse a duration that is not a whole number of traffic steps.

    A run advances by whole steps, so any other duration would silently
    become the next multiple of the step (30 s at 0.37 s steps: 30.34 s).

    Raises
    ------
    ConfigError
        Naming both values and the two nearest durations that work.
    """
    n = duration / step_length
    if n < 1 - _STEPS_TOL:
        raise ConfigError(f"step_length ({step_length:g} s) must not exceed duration ({duration:g} s)")
    if abs(n - round(n)) > _STEPS_TOL * max(1.0, n):
        lo, hi = math.floor(n), math.ceil(n)
        raise ConfigError(
            f"duration ({duration:g} s) must be a whole number of traffic steps (step_length {step_length:g} s): "
            f"{lo} steps make {lo * step_length:g} s, {hi} steps {hi * step_length:g} s"
        )


def check_output_path(path: str | os.PathLike, what: str) -> Path:
    """Check, before anything runs, that ``path`` can be written (without creating it).

    Raises
    ------
    ConfigError
        The folder does not exist, the path is a folder, or it is not writable.
    """
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{what} {str(p)!r} is a folder, not a file")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise ConfigError(f"{what} {str(p)!r}: folder {str(folder)!r} does not exist")
    if p.exists():
        try:  # opening to append changes nothing, and is the only test that holds for every user (root too)
            with open(p, "a", encoding="utf-8"):
                pass
        except OSError as e:
            raise ConfigError(f"{what} {str(p)!r} is not writable ({e.strerror or e})") from e
    elif not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} {str(p)!r}: folder {str(folder)!r} is not writable")
    return p


def make_simulation(
    run: RunConfig | Mapping[str, Any] | None = None, /, *, trace: str | Path | IO[str] | None = None, **keywords: Any
):
    """A ready :class:`~v2i.simulation.Simulation` for a run description."""
    from .simulation import Simulation

    return Simulation(resolve(run, trace=trace, **keywords))


def run_config(
    cfg: RunConfig, trace: str | Path | IO[str] | None = None, progress: Callable[[float, float], None] | None = None
):
    """Run one :class:`~v2i.config.RunConfig` to its end and return its :class:`~v2i.result.Result`."""
    return make_simulation(cfg, trace=trace).run(progress=progress)


__all__ = [
    "DEFAULTS",
    "Parts",
    "check",
    "check_output_path",
    "check_time_grid",
    "make_simulation",
    "resolve",
    "run_config",
]
