"""SUMO as a traffic backend, in process through libsumo.

The backend-neutral :class:`~v2i.scenario.Scenario` is compiled by netconvert
(:mod:`v2i.traffic.sumo_build`, cached by content hash); the run's trips become
SUMO ``<trip>`` elements (origin and destination edges only, no route), which
SUMO routes at insertion on the fastest path given the traffic then: every
vehicle has a rerouting device (``--device.rerouting.probability 1``) whose
edge weights follow the measured speeds, and with ``--device.rerouting.period
0`` it routes once, at insertion (https://sumo.dlr.de/docs/Demand/Automatic_Routing.html).
Vehicles enter at speed 0 at the start of their origin edge
(``departPos="base" departSpeed="0"``) and leave at the end of their
destination (SUMO's default ``arrivalPos``).

Lights are driven only from the Simulation: :meth:`SumoBackend.set_signal`
writes the junction's state string with ``trafficlight.setRedYellowGreenState``
(each incoming edge mapped to its link indices), which puts the TLS in SUMO's
"online" mode until the next call. The net also carries the open-loop program
(same phases), which is what a bare SUMO run of the built net executes.

Vehicle states are read only when the Simulation asks (an open-loop run
reads none), at most once per step, with libsumo's getters for position,
speed, lane and lane position: they are direct library calls, and four per
vehicle cost less than subscriptions, which SUMO fills inside every
``simulationStep`` (the step itself takes about twice as long with four
variables subscribed per vehicle) and hands back as one Python dict per
vehicle (docs/performance.md, "The SUMO backend").

Modelling choices (documented here, honoured by every run):

* Car following: SUMO's Krauss model with SUMO's defaults for passenger cars
  (``accel`` 2.6 m/s², ``decel`` 4.5 m/s², ``sigma`` 0.5, ``tau`` 1 s, length
  5 m, min gap 2.5 m), except ``speed_dev`` = 0: every driver's desired speed
  is the speed limit, as in the automaton, so both backends answer the same
  question. All are constructor parameters.
* No teleporting (``--time-to-teleport -1``): a jammed vehicle waits, it does
  not jump ahead; conservation ``inserted = ended + running`` holds either way.
* Clock: SUMO's step labelled ``t`` moves the vehicles over ``(t - dt, t]``
  and then inserts new ones, and ``simulation.getTime()`` returns ``t + dt``
  after it. ``time`` is the label ``t`` of the state held, so positions,
  insertions and arrivals carry SUMO's own times (the trip log equals SUMO's
  tripinfo ``depart``/``arrival``). ``load`` runs the first step (labelled 0,
  insertions only), so at time 0 the vehicles due at 0 are in, as with the
  automaton.
* libsumo holds one simulation per process; a second concurrent backend in
  the same process is refused (sweeps run SUMO runs in separate processes).
"""

from __future__ import annotations

import collections
import itertools
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from xml.sax.saxutils import quoteattr

import attrs
import numpy as np

from .. import validate as v
from ..errors import BackendUnavailable, ConfigError, SimulationError
from ..scenario import Scenario, Trips
from . import sumo_build
from .base import COLORS, VEHICLE_COLUMNS, TrafficCounts, TripLog, VehicleStates
from .sumo_inputs import QUIET_ARGS

#: The backend currently holding libsumo's (single) simulation in this process.
_ACTIVE: SumoBackend | None = None

#: Lane info of a lane missing from the build's map (never expected): no edge.
_NO_LANE = (-1.0, 0.0, 1.0, -1.0)

EQUIPPED_TYPE = "v2i_equipped"
UNEQUIPPED_TYPE = "v2i_unequipped"


def _import_libsumo():
    try:
        import libsumo
    except ImportError as e:
        raise BackendUnavailable(
            "the SUMO backend needs libsumo and the SUMO wheels: pip install eclipse-sumo libsumo sumolib"
        ) from e
    return libsumo


def _import_traci():
    try:
        import traci
    except ImportError as e:
        raise BackendUnavailable("SumoBackend(gui=True) needs traci: pip install traci eclipse-sumo") from e
    return traci


@attrs.frozen(kw_only=True)
class SumoVehicleType:
    """Car-following parameters of every vehicle (SUMO's Krauss model).

    Attributes
    ----------
    accel, decel : float
        m/s², maximum acceleration and comfortable deceleration.
    sigma : float
        Driver imperfection in [0, 1] (Krauss dawdling).
    tau : float
        s, desired time headway.
    length, min_gap : float
        m, vehicle length and standstill gap.
    speed_dev : float
        Standard deviation of the drivers' speed factor (0: everyone drives
        at the limit). v2i's default is 0, SUMO's own default before 1.0 and
        the automaton's behaviour; SUMO 1.0 and later give the passenger type
        0.1, which lengthens the single junction's travel times by about 7 %
        (``--param traffic.vehicle_type.speed_dev=0.1`` selects it). A run
        reports the type it used (``traffic_extra`` of ``v2i run --json``).
    emergency_decel : float or None
        m/s², the hardest braking a vehicle ever applies (None: SUMO's default
        for passenger cars, 9 m/s² since SUMO 1.0). Before 1.0 the bound was
        ``decel`` itself; the ``paper2016`` preset sets it so
        (docs/backends.md, "The paper's baseline").
    """

    accel: float = attrs.field(default=2.6, validator=v.positive)  # m/s²
    decel: float = attrs.field(default=4.5, validator=v.positive)  # m/s²
    sigma: float = attrs.field(default=0.5, validator=v.probability)
    tau: float = attrs.field(default=1.0, validator=v.positive)  # s
    length: float = attrs.field(default=5.0, validator=v.positive)  # m
    min_gap: float = attrs.field(default=2.5, validator=v.non_negative)  # m
    speed_dev: float = attrs.field(default=0.0, validator=v.non_negative)
    emergency_decel: float | None = attrs.field(default=None, validator=attrs.validators.optional(v.positive))  # m/s²

    def xml(self, type_id: str, equipped: bool) -> str:
        """The ``vType`` element of this type as ``type_id``, coloured and tagged by ``equipped``."""
        color = "0,200,0" if equipped else "200,200,0"
        # Written only when set, so that the default type's XML (and every run with it) is unchanged.
        emergency = "" if self.emergency_decel is None else f' emergencyDecel="{self.emergency_decel}"'
        return (
            f'  <vType id="{type_id}" vClass="passenger" carFollowModel="Krauss" accel="{self.accel}" '
            f'decel="{self.decel}"{emergency} sigma="{self.sigma}" tau="{self.tau}" length="{self.length}" '
            f'minGap="{self.min_gap}" speedFactor="1" speedDev="{self.speed_dev}" color="{color}">\n'
            f'    <param key="v2i.equipped" value="{"1" if equipped else "0"}"/>\n'
            f"  </vType>"
        )


def _opt_number(name: str, value: float | None, fmt=repr) -> list[str]:
    return [] if value is None else [name, fmt(value)]


@attrs.frozen(kw_only=True)
class SumoNetOptions:
    """netconvert settings of the networks v2i builds (None: netconvert's own default).

    Each one set is appended to the build's netconvert options (and so to its
    cache key); with none set, the build is the one of every earlier run.
    https://sumo.dlr.de/docs/netconvert.html

    Attributes
    ----------
    limit_turn_speed : float or None
        m/s², ``--junctions.limit-turn-speed``: the lateral acceleration that
        caps a vehicle's speed through a turn (netconvert's default 5.5 since
        SUMO 1.0; -1 removes the cap, as before 1.0).
    junction_radius : float or None
        m, ``--default.junctions.radius``: the corner radius of junction
        shapes (default 4 since SUMO 1.0, 1.5 before).
    corner_detail : int or None
        ``--junctions.corner-detail``: points of a rounded junction corner
        (default 5 since SUMO 1.0, 0 before).
    """

    limit_turn_speed: float | None = attrs.field(default=None, validator=attrs.validators.optional(v.finite))
    junction_radius: float | None = attrs.field(default=None, validator=attrs.validators.optional(v.non_negative))
    corner_detail: int | None = attrs.field(default=None, validator=attrs.validators.optional(v.non_negative_int))

    def args(self) -> tuple[str, ...]:
        """The netconvert options of the settings given."""
        return (
            *_opt_number("--junctions.limit-turn-speed", self.limit_turn_speed),
            *_opt_number("--default.junctions.radius", self.junction_radius),
            *_opt_number("--junctions.corner-detail", self.corner_detail, str),
        )


@attrs.frozen(kw_only=True)
class SumoRouting:
    """How SUMO routes the trips at insertion (None: SUMO's own default).

    Every vehicle is routed once, when it enters, on the fastest path given
    the edge travel times the routing device has averaged so far.
    https://sumo.dlr.de/docs/Demand/Automatic_Routing.html

    Attributes
    ----------
    adaptation_weight : float or None
        ``--device.rerouting.adaptation-weight``: the edge speeds are an
        exponential average, ``w * prior + (1 - w) * current`` every second.
        SUMO's default since it has a moving average instead (``adaptation_steps``
        180); before, exponential with 0.5 was the default.
    adaptation_steps : int or None
        ``--device.rerouting.adaptation-steps``: a moving average over that
        many updates (SUMO's default 180; exclusive with ``adaptation_weight``).
    pre_period : float or None
        s, ``--device.rerouting.pre-period``: how often a vehicle still waiting
        to enter is routed again (60 since SUMO 1.0, 1 before).
    adaptation_interval : float or None
        s, ``--device.rerouting.adaptation-interval``: how often the edge
        speeds are updated (SUMO's default 1 s); 0 never updates them, so every
        trip takes the fastest path of the empty network (as routes computed
        beforehand by duarouter would).
    """

    adaptation_weight: float | None = attrs.field(default=None, validator=attrs.validators.optional(v.probability))
    adaptation_steps: int | None = attrs.field(default=None, validator=attrs.validators.optional(v.positive_int))
    pre_period: float | None = attrs.field(default=None, validator=attrs.validators.optional(v.positive))
    adaptation_interval: float | None = attrs.field(
        default=None, validator=attrs.validators.optional(v.non_negative)
    )  # s

    def __attrs_post_init__(self) -> None:
        if self.adaptation_weight is not None and self.adaptation_steps is not None:
            raise ConfigError(
                f"routing.adaptation_weight ({self.adaptation_weight:g}) and routing.adaptation_steps "
                f"({self.adaptation_steps}) exclude each other: SUMO averages one way or the other"
            )

    def args(self) -> tuple[str, ...]:
        """The SUMO options of the settings given."""
        return (
            *_opt_number("--device.rerouting.adaptation-weight", self.adaptation_weight),
            *_opt_number("--device.rerouting.adaptation-steps", self.adaptation_steps, str),
            *_opt_number("--device.rerouting.pre-period", self.pre_period),
            *_opt_number("--device.rerouting.adaptation-interval", self.adaptation_interval),
        )


def trips_xml(scenario: Scenario, trips: Trips, vtype: SumoVehicleType) -> str:
    """SUMO routes file of ``trips``: one ``<trip>`` per row, id = row number.

    Equipped vehicles have vType :data:`EQUIPPED_TYPE` (param ``v2i.equipped``
    = 1), the others :data:`UNEQUIPPED_TYPE`.
    """
    ids = [e.id for e in scenario.network.edges]
    quoted = [quoteattr(e) for e in ids]
    lines = ["<routes>", vtype.xml(EQUIPPED_TYPE, True), vtype.xml(UNEQUIPPED_TYPE, False)]
    types = np.where(trips.equipped, EQUIPPED_TYPE, UNEQUIPPED_TYPE)
    for k in range(len(trips)):
        lines.append(
            f'  <trip id="{k}" type="{types[k]}" depart="{trips.depart[k]:.3f}" from={quoted[trips.origin[k]]} '
            f'to={quoted[trips.destination[k]]} departLane="best" departPos="base" departSpeed="0"/>'
        )
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def sumo_options(
    *,
    net_file: str | Path,
    route_file: str | Path,
    step_length: float,
    seed: int,
    time_to_teleport: float = -1.0,
    extra: tuple[str, ...] = (),
) -> list[str]:
    """The command-line options of a SUMO run of ``net_file`` and ``route_file``.

    Shared by the backend and the bare-libsumo benchmark, so both run the same
    simulation.
    """
    return [
        "-n",
        str(net_file),
        "-r",
        str(route_file),
        "--step-length",
        repr(float(step_length)),
        "--seed",
        str(int(seed)),
        "--begin",
        "0",
        "--time-to-teleport",
        repr(float(time_to_teleport)),
        "--device.rerouting.probability",
        "1",
        "--device.rerouting.period",
        "0",
        *QUIET_ARGS,
        *extra,
    ]


class SumoBackend:
    """The microscopic simulator SUMO, in process (libsumo) or with its GUI (TraCI).

    Parameters
    ----------
    gui : bool
        Run ``sumo-gui`` through TraCI for visual inspection (needs a display).
    vehicle_type : SumoVehicleType, optional
        Car-following parameters (SUMO's defaults, ``speed_dev`` 0).
    time_to_teleport : float
        s, SUMO's ``--time-to-teleport``; -1 (default) disables teleporting.
    time_to_impatience : float or None
        s, SUMO's ``--time-to-impatience``: the wait after which a driver at a
        yielding link grows impatient (None: SUMO's default, 180 s; before SUMO
        0.30 it was ``time_to_teleport``, 300 s by default).
    net : SumoNetOptions, optional
        netconvert settings of the built network (None: netconvert's defaults).
        They apply to the networks v2i builds, not to a user's own net file.
    routing : SumoRouting, optional
        How trips are routed at insertion (None: SUMO's defaults).
    sumo_args : tuple of str
        Extra SUMO options, appended last.
    process : bool
        Run libsumo in a child process, each step overlapped with the V2I
        work of its interval (:mod:`v2i.traffic.process`): the same result,
        in less wall time where a second core is free. Not with ``gui``. A
        process that may not start children (a sweep's worker) runs it in
        process, to the same result.

    The ``paper2016`` preset (``--preset paper2016``, docs/backends.md, "The
    paper's baseline") sets several of these to SUMO's defaults of 2016.
    """

    name = "sumo"
    #: ``programs``: runs the traffic-light programs of a user's SUMO files itself.
    capabilities = frozenset({"routing", "lane_change", "gui", "programs"})

    def __init__(
        self,
        *,
        gui: bool = False,
        vehicle_type: SumoVehicleType | None = None,
        time_to_teleport: float = -1.0,
        time_to_impatience: float | None = None,
        net: SumoNetOptions | None = None,
        routing: SumoRouting | None = None,
        sumo_args: tuple[str, ...] = (),
        process: bool = False,
    ) -> None:
        self.gui = bool(gui)
        self.process = bool(process)
        if self.process and self.gui:
            raise ConfigError(
                "process=True and gui=True exclude each other: process runs libsumo in a child process, "
                "the GUI runs sumo-gui through TraCI from this one"
            )
        self.vehicle_type = vehicle_type if vehicle_type is not None else SumoVehicleType()
        self.time_to_teleport = float(time_to_teleport)
        if time_to_impatience is not None and not (float(time_to_impatience) >= 0):
            raise ConfigError(f"time_to_impatience must be >= 0 (s), got {time_to_impatience!r}")
        self.time_to_impatience = None if time_to_impatience is None else float(time_to_impatience)
        self.net = net if net is not None else SumoNetOptions()
        self.routing = routing if routing is not None else SumoRouting()
        for name, value, cls in (("net", self.net, SumoNetOptions), ("routing", self.routing, SumoRouting)):
            if not isinstance(value, cls):
                raise ConfigError(f"{name} must be a {cls.__name__}, got {value!r}")
        self.sumo_args = tuple(sumo_args)
        # Fail at construction, not mid-setup, when the wheels are missing.
        _import_traci() if self.gui else _import_libsumo()
        self._sumo = None  # libsumo or traci module while running
        self._tmp: Path | None = None
        self._time = 0.0
        # The reads of this step: (columns, equipped rows only, states).
        self._cache: list[tuple[frozenset[str], bool, VehicleStates]] = []

    def __repr__(self) -> str:
        vtype = "default" if self.vehicle_type == SumoVehicleType() else repr(self.vehicle_type)
        args = f", sumo_args={self.sumo_args!r}" if self.sumo_args else ""
        return f"SumoBackend(gui={self.gui}, time_to_teleport={self.time_to_teleport:g}, vehicle_type={vtype}{args})"

    def describe(self) -> dict:
        """The settings a run used, for its result (``traffic_extra``): the vehicle type, teleporting, ...

        Settings left at SUMO's defaults (None) are not listed, so a default
        run reports what it always did.
        """
        out = {"vehicle_type": attrs.asdict(self.vehicle_type), "time_to_teleport": self.time_to_teleport}
        if self.vehicle_type.emergency_decel is None:
            del out["vehicle_type"]["emergency_decel"]
        if self.time_to_impatience is not None:
            out["time_to_impatience"] = self.time_to_impatience
        for name, value in (("net", self.net), ("routing", self.routing)):
            given = {k: x for k, x in attrs.asdict(value).items() if x is not None}
            if given:
                out[name] = given
        return out  # not ``process``: where SUMO runs changes no result

    def _extra_args(self) -> tuple[str, ...]:
        """SUMO options of the settings given, then the user's own ``sumo_args``."""
        impatience = () if self.time_to_impatience is None else ("--time-to-impatience", repr(self.time_to_impatience))
        return (*impatience, *self.routing.args(), *self.sumo_args)

    # -- lifecycle -------------------------------------------------------------
    def load(self, scenario: Scenario, trips: Trips, rng: np.random.Generator) -> None:
        """Build (or reuse) the SUMO network, write the trips, start SUMO at t = 0."""
        global _ACTIVE
        if self._sumo is not None:
            raise SimulationError("this SumoBackend is already running; close() it before loading again")
        if _ACTIVE is not None and not self.gui:
            raise SimulationError(
                "libsumo runs one simulation per process and another SumoBackend is running; "
                "close it first, or run SUMO runs in separate processes"
            )
        if self.gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.name == "nt"):
            raise BackendUnavailable("SumoBackend(gui=True) needs a display (DISPLAY is not set); use gui=False")
        mod = _import_traci() if self.gui else _import_libsumo()
        self.scenario, self.trips = scenario, trips
        net = scenario.network
        self.step_length = float(scenario.step_length)
        self._tmp = Path(tempfile.mkdtemp(prefix="v2i-sumo-"))
        seed = int(rng.integers(0, 2**31 - 1))
        files = getattr(scenario, "sumo", None)
        self._begin = 0.0
        if files is not None and self.net.args():
            self._cleanup()
            raise ConfigError(
                f"traffic.net options ({', '.join(k for k, x in attrs.asdict(self.net).items() if x is not None)}) "
                f"apply to the networks v2i builds; scenario {scenario.name!r} runs its own net file as it is"
            )
        if files is not None:  # the user's own files, loaded as they are
            from . import sumo_inputs

            self.built = None
            self._begin = float(files.begin)
            if files.step_length is not None:  # SUMO's own step, several per v2i step
                k = round(self.step_length / files.step_length)
                if k < 1 or abs(k * files.step_length - self.step_length) > 1e-9:
                    self._cleanup()
                    raise ConfigError(
                        f"step_length ({self.step_length:g} s) must be a multiple of the SUMO "
                        f"configuration's step-length ({files.step_length:g} s)"
                    )
                self.step_length = float(files.step_length)
            try:
                opts = sumo_inputs.options(
                    files,
                    trips,
                    self._tmp,
                    step_length=self.step_length,
                    seed=seed,
                    time_to_teleport=self.time_to_teleport,
                    extra=self._extra_args(),
                    vtypes=tuple(getattr(scenario.demand, "vtypes", ())),
                )
            except BaseException:
                self._cleanup()
                raise
            lanes = sumo_build.lane_map(net, files.net)
            links = {j.id: None for j in net.junctions}
        else:
            built = sumo_build.build(net, what=f"scenario {scenario.name!r}", options=self.net.args())
            self.built = built
            route_file = self._tmp / "trips.rou.xml"
            route_file.write_text(trips_xml(scenario, trips, self.vehicle_type))
            opts = sumo_options(
                net_file=built.net_file,
                route_file=route_file,
                step_length=self.step_length,
                seed=seed,
                time_to_teleport=self.time_to_teleport,
                extra=self._extra_args(),
            )
            lanes = built.meta["lanes"]
            links = built.meta["links"]
        exe = str(sumo_build.binary("sumo-gui" if self.gui else "sumo"))
        if self.gui:
            opts += ["--start", "true", "--quit-on-end", "true"]
        try:
            if self.routing.adaptation_weight is not None and not self.gui:
                net_file = files.net if files is not None else built.net_file
                _reset_routing_average(mod, exe, net_file, net.edges[0].id, self._tmp)
            mod.start([exe, *opts])
        except Exception as e:
            self._cleanup()
            raise ConfigError(f"SUMO refused scenario {scenario.name!r}: {_message(e)}") from e
        self._sumo = mod
        if not self.gui:
            _ACTIVE = self
        # Lanes -> row of a table of (edge index, a, b, inner length); a lane
        # missing from the build's map (never expected) reads the last row, _NO_LANE.
        self._lane_table = np.array(
            [(val[0], val[1], val[2], val[3] if len(val) > 3 else -1.0) for val in lanes.values()] + [_NO_LANE],
            dtype=float,
        ).reshape(-1, 4)
        missing = len(lanes)
        self._lane_row = collections.defaultdict(lambda: missing, zip(lanes, itertools.count()))
        self._lane_ids = list(lanes)
        self._lane_index = np.arange(len(lanes), dtype=np.intp)
        self._getters = _vehicle_getters(mod)
        # Internal lanes: the vehicle is projected on the first segment of the
        # edge it is heading into (start point, unit direction), within [0, a].
        first = np.array([[*e.shape[0], *e.shape[1]] for e in net.edges], dtype=float).reshape(-1, 4)
        d = first[:, 2:] - first[:, :2]
        self._edge_p0 = first[:, :2]
        self._edge_u = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
        scale = np.array(
            [
                e.length / max(1e-12, sum(np.hypot(*np.subtract(q, p)) for p, q in zip(e.shape[:-1], e.shape[1:])))
                for e in net.edges
            ]
        )
        self._edge_scale = scale
        # Junction -> (incoming edge -> link indices, green char per link, current state).
        self._links: dict[str, tuple[dict[str, np.ndarray], np.ndarray, list[str]]] = {}
        for j in net.junctions:
            if links[j.id] is None:  # the net's own light: links as the picture has them
                jl = [[lk.from_edge, "G"] for lk in j.links]
            else:
                jl = links[j.id]
            by_edge = {e: np.array([i for i, (le, _) in enumerate(jl) if le == e], np.int64) for e in j.incoming}
            green = np.array([g for _, g in jl], dtype="<U1")
            self._links[j.id] = (by_edge, green, [mod.trafficlight.getRedYellowGreenState(j.id)])
        n = len(trips)
        self._inserted = np.full(n, np.nan)
        self._arrived = np.full(n, np.nan)
        self._n_inserted = 0
        self._n_arrived = 0
        self._time = float(mod.simulation.getTime()) - self._begin
        self._cache = []
        # SUMO's step labelled t moves vehicles over (t - dt, t] and then inserts
        # (labelled t); its first step, labelled 0, only inserts. Run it now, so
        # that after load the state is SUMO's time 0 with the vehicles due at 0
        # already in, as after the automaton's load.
        self._sumo_steps(1)

    def close(self) -> None:
        """Close SUMO and remove the run's temporary files; safe to call twice."""
        global _ACTIVE
        if self._sumo is not None:
            try:
                self._sumo.close()
            except Exception:
                pass  # already closed by SUMO after a fatal error
            self._sumo = None
        if _ACTIVE is self:
            _ACTIVE = None
        self._cleanup()

    def _cleanup(self) -> None:
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        try:
            self.close()
        except Exception:
            pass

    def _running(self):
        if self._sumo is None:
            raise SimulationError("SumoBackend is not running (load() it first, or it was closed)")
        return self._sumo

    # -- protocol --------------------------------------------------------------
    @property
    def time(self) -> float:
        """s, current simulated time."""
        return self._time

    def step(self, dt: float) -> None:
        """Advance ``dt`` seconds, a whole number of SUMO steps of ``step_length``.

        Raises
        ------
        ConfigError
            ``dt`` is not a positive multiple of the scenario's step length.
        SimulationError
            SUMO failed; the message names the simulated time and SUMO's own
            message, and SUMO is closed.
        """
        self._running()
        k = round(dt / self.step_length)
        if k < 1 or abs(k * self.step_length - dt) > 1e-9 * max(1.0, dt):
            raise ConfigError(
                f"dt must be a positive multiple of the SUMO step length ({self.step_length:g} s), got {dt!r}"
            )
        self._sumo_steps(k)

    def _sumo_steps(self, k: int) -> None:
        s = self._sumo
        for _ in range(k):
            try:
                t = float(s.simulation.getTime())  # the label of the step about to run
                s.simulationStep()
                departed = s.simulation.getDepartedIDList()
                arrived = s.simulation.getArrivedIDList()
            except Exception as e:
                self.close()
                raise SimulationError(f"SUMO failed at t={t - self._begin:g} s: {_message(e)}") from e
            t -= self._begin
            # SUMO's own depart/arrival (as in its tripinfo output)
            if departed:
                rows = np.fromiter(map(int, departed), np.int64, len(departed))
                self._inserted[rows] = t
                self._n_inserted += rows.size
            if arrived:
                rows = np.fromiter(map(int, arrived), np.int64, len(arrived))
                self._arrived[rows] = t
                self._n_arrived += rows.size
            self._time = t
        self._cache = []

    def vehicles(self, columns: frozenset[str] | None = None, *, equipped_only: bool = False) -> VehicleStates:
        """Vehicles in the network now, read from SUMO on demand, at most once per step and request.

        Parameters
        ----------
        columns : frozenset of str, optional
            The columns of :data:`~v2i.traffic.base.VEHICLE_COLUMNS` the
            caller reads (None: all). Only those are read from SUMO; the
            others hold nan (``edge``: -1). ``id``, ``equipped`` and
            ``depart_time`` are always filled.
        equipped_only : bool
            Only the equipped vehicles' rows are needed: the others are not
            read (and not returned).

        Notes
        -----
        Every vehicle's lane comes from SUMO's list of the vehicles of each
        lane (``lane.getLastStepVehicleIDs``, one call per lane of the net)
        where the net has fewer lanes than vehicles running, else from one
        ``vehicle.getLaneID`` per vehicle; the lists are used only when they
        hold exactly the vehicles running (no teleporting or parked vehicle,
        no lane outside the map), so both give the same states. Positions
        are read only where asked for, or where a vehicle on a junction's
        internal lane needs its position to place it on its next edge.
        """
        cols = VEHICLE_COLUMNS if columns is None else VEHICLE_COLUMNS & frozenset(columns)
        for have, only, vs in self._cache:
            if cols <= have and (only <= equipped_only):
                return vs
        self._running()
        vs = self._read(cols, equipped_only)
        self._cache.append((cols, equipped_only, vs))
        return vs

    def _read(self, cols: frozenset[str], equipped_only: bool, by_lanes: bool = True) -> VehicleStates:
        """One read of ``cols`` (all vehicles, or only the equipped ones) into columns sorted by id."""
        id_list, position, speed_of, lane_of, lane_pos, lane_vehicles = self._getters
        want_xy = "x" in cols or "y" in cols
        want_pos = "pos" in cols
        want_lane = want_pos or "edge" in cols
        running = self._n_inserted - self._n_arrived
        names = rows = None
        if by_lanes and want_lane and lane_vehicles is not None and 0 < len(self._lane_ids) <= running:
            # One call per lane gives every vehicle's lane; used only if it accounts for every vehicle.
            lists = list(map(lane_vehicles, self._lane_ids))
            counts = np.fromiter(map(len, lists), np.intp, len(lists))
            if int(counts.sum()) == running:
                names = list(itertools.chain.from_iterable(lists))
                rows = np.repeat(self._lane_index, counts)
        if names is None:
            names = id_list()
        n = len(names)
        if n == 0:
            return VehicleStates.empty()
        ids = np.fromiter(map(int, names), np.int64, n)
        if equipped_only:
            keep = self.trips.equipped[ids]
            if not keep.all():
                names = list(itertools.compress(names, keep.tolist()))
                ids = ids[keep]
                rows = None if rows is None else rows[keep]
                n = len(names)
                if n == 0:
                    return VehicleStates.empty()
        if want_lane and rows is None:
            rows = np.fromiter(map(self._lane_row.__getitem__, map(lane_of, names)), np.intp, n)
        nan = np.full(n, np.nan)
        x, y, speed, pos = nan, nan, nan, nan
        edge = np.full(n, -1, np.int32)
        if want_xy:
            xy = np.fromiter(itertools.chain.from_iterable(map(position, names)), float, 2 * n).reshape(n, 2)
            x, y = xy[:, 0], xy[:, 1]
        if "speed" in cols:
            speed = np.fromiter(map(speed_of, names), float, n)
        if want_lane:
            lane = self._lane_table[rows]
            edge = lane[:, 0].astype(np.int32)
        if want_pos:
            pos = lane[:, 1] + lane[:, 2] * np.fromiter(map(lane_pos, names), float, n)
            inner = lane[:, 3]
            k = np.flatnonzero((inner >= 0) & (edge >= 0))  # on a junction's internal lane
            if k.size:
                if want_xy:
                    at = np.column_stack([x[k], y[k]])
                else:
                    sub = list(map(names.__getitem__, k.tolist()))
                    at = np.fromiter(itertools.chain.from_iterable(map(position, sub)), float, 2 * k.size)
                    at = at.reshape(-1, 2)
                e = edge[k]
                along = np.einsum("ij,ij->i", at - self._edge_p0[e], self._edge_u[e]) * self._edge_scale[e]
                pos[k] = np.clip(along, 0.0, inner[k])
        order = np.argsort(ids, kind="stable")
        ids = ids[order]
        if rows is not None and ids.size > 1 and not (ids[1:] > ids[:-1]).all():
            # A vehicle in two lanes' lists (never seen): read it the per-vehicle way.
            return self._read(cols, equipped_only, by_lanes=False)
        return VehicleStates(
            id=ids,
            x=x[order],
            y=y[order],
            speed=speed[order],
            edge=edge[order],
            pos=pos[order],
            equipped=self.trips.equipped[ids],
            depart_time=self._inserted[ids],
        )

    def set_signal(self, junction: str, state: Mapping[str, str], links: str | None = None) -> None:
        """Show ``state`` (incoming edge -> ``G``/``y``/``r``) at ``junction``.

        A green link gets the character of its phase in the built program
        (``G``, or ``g`` for a permissive turn); approaches not named keep
        their current colour. ``links``, a state string over the light's own
        link indices (a light of the user's net), is shown as it is.
        """
        s = self._running()
        try:
            by_edge, green, current = self._links[junction]
        except KeyError:
            valid = ", ".join(sorted(self._links))
            raise ConfigError(f"unknown junction {junction!r} (junctions: {valid})") from None
        if links is not None:
            if len(links) != len(current[0]):
                raise ConfigError(f"junction {junction!r}: state {links!r} needs {len(current[0])} link letters")
            if links != current[0]:
                try:
                    s.trafficlight.setRedYellowGreenState(junction, links)
                except Exception as e:
                    self.close()
                    raise SimulationError(
                        f"SUMO failed at t={self._time:g} s setting {junction!r}: {_message(e)}"
                    ) from e
                current[0] = links
            return
        chars = list(current[0])
        for edge, color in state.items():
            idx = by_edge.get(edge)
            if idx is None:
                raise ConfigError(
                    f"junction {junction!r}: {edge!r} is not one of its approaches ({', '.join(by_edge)})"
                )
            if color not in COLORS:
                raise ConfigError(f"junction {junction!r}: colour must be one of {COLORS}, got {color!r}")
            for i in idx:
                chars[i] = green[i] if color == "G" else color
        new = "".join(chars)
        if new != current[0]:
            try:
                s.trafficlight.setRedYellowGreenState(junction, new)
            except Exception as e:
                self.close()
                raise SimulationError(f"SUMO failed at t={self._time:g} s setting {junction!r}: {_message(e)}") from e
            current[0] = new

    def signal_state(self, junction: str) -> str:
        """SUMO's current state string of ``junction`` (one character per link)."""
        return self._running().trafficlight.getRedYellowGreenState(junction)

    def counts(self) -> TrafficCounts:
        """Vehicles inserted, ended, running and waiting so far."""
        running = self._n_inserted - self._n_arrived
        due = int(np.searchsorted(self.trips.depart, self._time, side="right")) if len(self.trips) else 0
        return TrafficCounts(
            inserted=self._n_inserted, ended=self._n_arrived, running=running, waiting=max(0, due - self._n_inserted)
        )

    def trip_log(self) -> TripLog:
        """Insertion and arrival times (s) of every trip so far (nan where not yet)."""
        return TripLog(inserted=self._inserted.copy(), arrived=self._arrived.copy())


def _vehicle_getters(mod) -> tuple:
    """``getIDList``, ``getPosition``, ``getSpeed``, ``getLaneID``, ``getLanePosition`` and the lanes' vehicle lists.

    With libsumo, the functions of its compiled module ``libsumo._libsumo``
    (``vehicle_getPosition`` ...), which ``libsumo.vehicle.getPosition`` and
    the others only call through (``libsumo/libsumo.py``, SWIG's wrapper,
    SUMO 1.x): the same values without a Python frame per call, about a
    third of the cost of reading a vehicle; the last is
    ``lane_getLastStepVehicleIDs``. TraCI (the GUI) has only the domains'
    methods, and reads every vehicle's lane itself (None for the last).
    """
    raw = getattr(mod, "_libsumo", None)
    names = ("getIDList", "getPosition", "getSpeed", "getLaneID", "getLanePosition")
    if (
        raw is not None
        and all(hasattr(raw, f"vehicle_{f}") for f in names)
        and hasattr(raw, "lane_getLastStepVehicleIDs")
    ):
        return (*(getattr(raw, f"vehicle_{f}") for f in names), raw.lane_getLastStepVehicleIDs)
    return (*(getattr(mod.vehicle, f) for f in names), None)


def _reset_routing_average(mod, exe: str, net_file, edge: str, tmp: Path) -> None:
    """Leave SUMO's routing engine averaging exponentially, whatever ran before in this process.

    SUMO keeps the averaging mode of its routing engine in a static
    (``MSRoutingEngine::myAdaptationSteps``) that a simulation sets only when
    it does not give ``--device.rerouting.adaptation-weight`` alone, and that
    closing a simulation does not reset: in one process, a run with
    ``adaptation_weight`` after a run with SUMO's default moving average would
    silently average over 180 steps. A one-vehicle, two-step simulation with
    ``--device.rerouting.adaptation-steps 0`` sets it back to the exponential
    average a fresh process has, so the run is the same in any process
    (checked by tests/traffic/test_sumo.py).
    """
    route = tmp / "reset.rou.xml"
    route.write_text(f'<routes><trip id="reset" depart="0" from={quoteattr(edge)} to={quoteattr(edge)}/></routes>\n')
    mod.start(
        [
            exe,
            "-n",
            str(net_file),
            "-r",
            str(route),
            "--device.rerouting.probability",
            "1",
            "--device.rerouting.adaptation-steps",
            "0",
            *QUIET_ARGS,
        ]
    )
    try:
        mod.simulationStep()
        mod.simulationStep()
    finally:
        mod.close()


def _message(e: BaseException) -> str:
    msg = " ".join(str(e).split())
    return msg or type(e).__name__
