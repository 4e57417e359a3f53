"""The loop that composes a traffic backend, a comm backend, a V2I protocol and controllers.

One traffic step of ``scenario.step_length`` seconds at a time:

1. the signal heads are advanced to the step's start and their colours are
   handed to the traffic backend (the traffic sees them for the whole step);
2. the application ticks that fall within the step (every
   :attr:`Simulation.tick` seconds, 0.5 s with the defaults of docs/model.md) run on the vehicle
   positions at the step's start, as a GPS fix taken then: deliveries from
   the comm backend are handled by the V2I application protocol
   (:mod:`v2i.protocols`: with ``paper``, RSUs beacon, vehicles connect,
   report and answer), controllers decide, and requests reach the signal
   heads;
3. the traffic advances by one step, and the comm backend gets the new
   positions.

Messages a model delivers within the same instant (the ideal channel) are
handled within the same tick, so an election, the "elected" message, the
vehicle's request and the switch happen in one tick; messages that take time
are handled at the first tick after their arrival, with their true arrival
time.
"""

from __future__ import annotations

import inspect
import json
import math
import time as _time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from . import trace as trace_records
from .comm.base import CommBackend
from .control.base import Decision, Zones, program_timing
from .control.fixed import FixedCycle
from .control.program import Program
from .control.signal import DueBank, SignalHead, approach_colors
from .control.sources import Observer, PerfectSource, view_reads
from .errors import ConfigError, SimulationError, V2IError
from .faults import FaultInjector
from .params import READINGS, V2IParams
from .protocols.base import V2IProtocol
from .resolve import Parts, resolve
from .result import Result, action_interval, mean_or_none
from .rng import Streams
from .scenario import Scenario
from .scenarios.sumo_picture import state_kind
from .traffic.base import TrafficBackend
from .types import VEHICLE_BASE, VEHICLE_COLUMNS, JunctionView, KnownVehicles

_EPS = 1e-9


class Simulation:
    """One run: a scenario on a traffic backend, a comm backend, a V2I protocol and a controller.

    Every argument is checked, and every part built, by
    :func:`v2i.resolve.resolve`, the same function that checks ``v2i run``
    and the sweeps, so a configuration is accepted or refused the same way
    from Python and from the command line (docs/configuration.md).

    Parameters
    ----------
    scenario : Scenario, str or Parts
        A Scenario, a registered scenario name (``"single-junction"``,
        ``"grid"``, ...: built with its defaults), or the
        :class:`~v2i.resolve.Parts` of :func:`v2i.resolve.resolve` (then no
        other argument).
    traffic : str or TrafficBackend
        Registry name (``"ca"``, ``"sumo"``, ...) or an instance (default ``ca``).
    comm : str or CommBackend
        Registry name (``"ideal"``, ``"statistical"``, ``"event"``) or an instance.
    protocol : str or V2IProtocol
        The V2I application protocol: registry name (``"paper"``, the
        default, or ``"bsm"``; ``v2i.protocols.PROTOCOLS``) or an instance.
    controller : str or callable
        Registry name of the controller of the equipped junctions
        (``v2i.control.CONTROLLERS``), or a factory called as
        ``factory(junction, params, **controller_options)``; unequipped
        junctions run the fixed cycle.
    source : str, optional
        Information source of the controller (default: the controller's own).
    params : V2IParams or mapping, optional
        Table II defaults if omitted; a mapping may give V2IParams fields,
        controller parameters and ``traffic.X`` / ``comm.X`` backend options
        by name (each checked, text converted).
    seed : int
        Seeds every random stream of the run.
    controller_options : dict, optional
        Keyword parameters of the controller's constructor.
    trace : path or text file, optional
        Where to write JSON lines: a ``run`` header, one ``signal`` record per
        change of a light, one ``election`` record per elected vehicle and one
        ``sample`` (queues, RSU maps) per step (:mod:`v2i.trace`); a path is
        checked (folder exists, writable) before anything runs.
    **settings
        Run settings of a scenario given by name: ``demand``, ``penetration``,
        ``equipped_junctions``, ``duration``, ``step_length``, ``net_file``,
        ``grid_size``, ``sumocfg``, ``routes``, ``additional``
        (``Simulation("grid", penetration=0.8)``, ``Simulation("sumo",
        sumocfg="city.sumocfg")``), and ``preset``, a named set of
        traffic-backend settings (``Simulation("grid", traffic="sumo",
        preset="paper2016")``; :mod:`v2i.presets`).

    Raises
    ------
    ConfigError, UnknownBackend, IncompatibleBackends
        From :func:`v2i.resolve.resolve`: naming the argument, the value and
        what is accepted.
    """

    #: Use a controller class's ``decide_batch`` (one call for all its due
    #: junctions) where it offers one; False goes through each controller's
    #: ``decide`` (the results are the same).
    batch_decisions = True

    def __init__(
        self,
        scenario: Scenario | str | Parts,
        *,
        traffic: str | TrafficBackend | None = None,
        comm: str | CommBackend | None = None,
        protocol: str | V2IProtocol | None = None,
        controller: str | Callable[..., Any] | None = None,
        source: str | None = None,
        params: V2IParams | Mapping[str, Any] | None = None,
        seed: int = 0,
        controller_options: Mapping[str, Any] | None = None,
        trace: str | Path | IO[str] | None = None,
        **settings: Any,
    ) -> None:
        # Every argument is checked, and every part built, by the one resolver
        # that also checks the CLI's runs and the sweeps' (v2i.resolve).
        if isinstance(scenario, Parts):
            given = dict(
                traffic=traffic,
                comm=comm,
                protocol=protocol,
                controller=controller,
                source=source,
                params=params,
                controller_options=controller_options,
                trace=trace,
                **settings,
            )
            extra = sorted(k for k, val in given.items() if val is not None)
            if extra or seed != 0:
                raise ConfigError(
                    f"Simulation(parts) takes no other argument (got {', '.join(extra) or 'seed'}): "
                    "the parts are resolved already"
                )
            parts = scenario
        else:
            parts = resolve(
                scenario=scenario,
                traffic=traffic,
                comm=comm,
                protocol=protocol,
                controller=controller,
                source=source,
                params=params,
                seed=seed,
                controller_options=controller_options,
                trace=trace,
                **settings,
            )
        self.parts = parts
        self.scenario = parts.scenario
        self.params = parts.params
        self.seed = parts.seed
        self.streams = Streams.from_seed(parts.seed)
        self.traffic = parts.traffic
        if getattr(self.traffic, "process", False) is True:  # run in a child process (v2i.traffic.process)
            from .traffic.process import TrafficProcess, can_start_children

            if can_start_children():  # a sweep's worker may not: the backend runs here, to the same result
                self.traffic = TrafficProcess(self.traffic)
        self.comm = parts.comm
        self.protocol = parts.protocol
        self.controller_name = parts.controller_name
        self.source = parts.source
        self._factory = parts.controller
        self._options = dict(parts.controller_options)
        self._trace_arg = parts.trace
        self._trace: IO[str] | None = None
        self._own_trace = False
        self._setup()

    def __repr__(self) -> str:
        return (
            f"Simulation({self.scenario.name!r}, traffic={getattr(self.traffic, 'name', '?')!r}, "
            f"comm={getattr(self.comm, 'name', '?')!r}, protocol={_name(self.protocol)!r}, "
            f"controller={self.controller_name!r}, "
            f"source={self.source!r}, seed={self.seed}, t={self.time:g}/{self.scenario.duration:g} s)"
        )

    # -- construction ------------------------------------------------------------
    def _make_controller(self, junction):
        try:
            return self._factory(junction, self.params, **self._options)
        except TypeError as e:
            raise ConfigError(
                f"controller {self.controller_name!r}: bad parameter(s) {sorted(self._options)}: {e}"
            ) from e

    def _setup(self) -> None:
        self._realise_demand()
        self._build_controllers()
        self._attach_v2i()
        self._attach_faults()
        self._attach_security()
        self._build_sources()
        self._tick_index = 0
        self._shown: list[dict[str, str] | None] = [None] * len(self.scenario.network.junctions)
        # s, each head's next transition (kept by the heads), and whose colours changed since last shown:
        # the loop touches only the heads that have something to do.
        self._heads_due = DueBank(np.empty(len(self.heads)))
        for k, h in enumerate(self.heads):
            h.bind(self._heads_due, k)
        self._head_changed = set(range(len(self.heads)))
        self._due_comm = self._next_due = None  # see _pump
        self._vs = None
        self._overlapped = getattr(self.traffic, "overlaps_ticks", False) is True  # see step
        self._radio_due = None  # see _update_radio
        self._observe()
        self.elections = 0
        self._closed = False
        self._wall = 0.0

    def _realise_demand(self) -> None:
        """Draw the trips and equipped sets, and load them into the traffic backend."""
        sc = self.scenario
        real = sc.realise(self.streams.demand)
        self.trips = real.trips
        self.equipped_junctions = real.equipped_junctions
        self.equipped_idx = np.array(sorted(sc.network.junction_index[j] for j in real.equipped_junctions), np.int64)
        self.traffic.load(sc, self.trips, self.streams.traffic)

    def _build_controllers(self) -> None:
        """The chosen controller at equipped junctions, the fixed cycle elsewhere, a signal head each."""
        net = self.scenario.network
        self.controllers = []
        self.heads: list[SignalHead] = []
        equipped = set(self.equipped_idx.tolist())
        if getattr(self._factory, "wants_scenario", False):  # open-loop plans computed from the demand (Webster)
            self._options.setdefault("scenario", self.scenario)
        # A scenario of SUMO files keeps each light's own program where no
        # controller of ours runs; a backend that runs SUMO programs runs it.
        sc = self.scenario
        open_loop = Program if getattr(sc, "sumo", None) is not None else FixedCycle
        for k, j in enumerate(net.junctions):
            ctl = self._make_controller(j) if k in equipped else open_loop(j, self.params)
            self.controllers.append(ctl)
            self.heads.append(SignalHead(j, ctl.timing))
        runs_programs = getattr(sc, "sumo", None) is not None and "programs" in getattr(
            self.traffic, "capabilities", ()
        )
        if self.params.priority_clock == "offset":
            # One offset per junction (network order) from its own stream, so
            # the reading shifts no other draw.
            offsets = self.streams.priority.uniform(0.0, self.params.cycle_duration, len(net.junctions))
            for ctl, off in zip(self.controllers, offsets.tolist()):
                if hasattr(ctl, "clock_offset"):
                    ctl.clock_offset = off
        self._native = [runs_programs and getattr(c, "native", False) for c in self.controllers]
        # A light the backend runs itself (an actuated program may stretch or skip phases): the
        # trace records what it shows, read back from the backend, not the head's static program.
        self._native_idx = [k for k, n in enumerate(self._native) if n]
        self._native_shown: dict[int, dict[str, str]] = {}
        # Its green onsets (mean action interval) are the ones SUMO made, read back each step.
        self._native_onsets: dict[int, list[float]] = {k: [] for k in self._native_idx}
        self._native_state: dict[int, str] = {}
        self._intervals = np.array([c.interval for c in self.controllers], float)
        # (junction index, edge index) -> the phase giving that approach green, for the requests.
        edge_index = {e.id: k for k, e in enumerate(net.edges)}
        self._request_phase = {
            (k, edge_index[eid]): j.phase_of(eid)
            for k, j in enumerate(net.junctions)
            for eid in j.incoming
            if eid in edge_index
        }
        self.next_decide = np.where(np.isfinite(self._intervals), 0.0, np.inf)
        # A request answers a decision; an open-loop controller (interval inf)
        # never decides, so a request at its junction is not its own.
        self._takes_requests = np.isfinite(self._intervals)

    def _attach_v2i(self) -> None:
        """RSU nodes on the comm backend, and the V2I protocol's applications."""
        net, p = self.scenario.network, self.params
        rsu_xy = np.array([[net.junctions[k].x, net.junctions[k].y] for k in self.equipped_idx]).reshape(-1, 2)
        self.comm.attach(self.equipped_idx, rsu_xy, p, self.streams.comm)
        self.tick = min(p.beacon_interval, p.position_send_interval, p.election_interval)
        self.protocol.attach(
            net, self.equipped_idx, len(self.trips), p, self.streams.control, self.tick, app_rng=self.streams.app
        )
        expect = getattr(self.protocol, "expect_duration", None)  # optional (v2i.protocols.base)
        if callable(expect):
            expect(float(self.scenario.duration))
        # The V2I protocol runs where a controller reads it; an open-loop or
        # ground-truth run has no RSU traffic (its comm indicators are null).
        self.v2i_active = self.source == "v2i" and self.equipped_idx.size > 0

    def _attach_faults(self) -> None:
        """The run's faults (docs/faults.md); without any, the protocol talks to the comm backend itself."""
        faults = self.parts.faults
        self.faults = None
        self._link = self.comm  # what the protocol sends through
        if faults is not None:
            self.faults = FaultInjector(faults, self.scenario.network, self.equipped_idx, self.streams.faults)
            self._link = self.faults.link(self.comm)
            # The timing each junction's controller runs with, restored after a fallback to the program.
            self._own_timing = [h.timing for h in self.heads]

    def _attach_security(self) -> None:
        """The run's attack and defences (docs/security.md); without any, nothing changes.

        The applications send through the security layer's channel (attacking
        vehicles tamper, authentication signs), which sends through the fault
        link; the attackers' own frames take the fault link too.
        """
        spec = self.parts.security
        self.security = None
        self._radio = self._link
        if self.v2i_active and spec is not None and spec.active:
            from .security import SecurityLayer

            net, p = self.scenario.network, self.params
            self.security = SecurityLayer(spec)
            self.security.attach(
                network=net,
                rsus=self.equipped_idx,
                trips=self.trips,
                params=p,
                protocol=self.protocol,
                tick=self.tick,
                rng=self.streams.security,
            )
            self._link = self.security.channel(self._radio)

    def _update_faults(self, tau: float) -> None:
        """Open and close the fault windows at ``tau``; junctions whose RSU cannot hear run their program."""
        start, end = self.faults.update(tau)
        net = self.scenario.network
        for j in start:
            # The program the junction would run without an RSU (docs/faults.md, "Fallback").
            self.heads[j].retime(program_timing(net.junctions[j]), tau)
            self._takes_requests[j] = False
            self.next_decide[j] = np.inf
        for j in end:
            self.heads[j].retime(self._own_timing[j], tau)
            self._takes_requests[j] = bool(np.isfinite(self._intervals[j]))
            if np.isfinite(self._intervals[j]):
                self.next_decide[j] = tau
        for rec in self.faults.take_records():
            self._record(rec)

    def _build_sources(self) -> None:
        """Ground truth and detectors where the source needs them, and the batch decisions offered."""
        net, sc = self.scenario.network, self.scenario
        self.perfect = PerfectSource(net) if self.source == "perfect" else None
        zones = next((c.zones for c in self.controllers if getattr(c, "zones", None) is not None), Zones())
        # What the controllers read of the source's aggregates: only that is computed and read. A
        # controller that never decides but reads the source (an agent's, through view()) counts.
        fields = view_reads(
            c
            for c, dt in zip(self.controllers, self._intervals.tolist())
            if math.isfinite(dt) or self.source in getattr(c, "sources", ())
        )
        self.observer = Observer(net, self.source, zones, len(self.trips), sc.step_length, fields=fields)
        self._read_columns, self._read_equipped = self._vehicle_read()
        self._needs_states = self._read_columns is None or bool(self._read_columns)
        # A backend written before vehicles() took what the run reads is asked for everything.
        try:
            params = inspect.signature(self.traffic.vehicles).parameters
        except (TypeError, ValueError):  # a builtin without a signature
            params = {}
        self._read_kwargs = "columns" in params and "equipped_only" in params
        self._batch_groups = self._batch_decision_groups()
        self._decide_plans: dict[bytes, tuple[list, list[int]]] = {}

    def _vehicle_read(self) -> tuple[frozenset[str] | None, bool]:
        """What the run reads of the vehicles after each step: (columns, only the equipped vehicles' rows).

        Columns are those of :data:`~v2i.traffic.base.VEHICLE_COLUMNS` (None:
        all; empty: no read at all). The V2I protocol gets the equipped
        vehicles (the columns it declares in a ``reads`` attribute of its own
        class, all if it declares none: :func:`protocol_reads`) and the radio
        their positions; the information source, the attackers and the
        trace read every vehicle.
        """
        cols: set[str] = set()
        equipped_only = True
        if self.v2i_active and bool(self.trips.equipped.any()):
            reads = protocol_reads(self.protocol)
            cols |= VEHICLE_COLUMNS if reads is None else (reads | {"x", "y"})  # the radio places the nodes
            if self.security is not None:  # the attackers know every vehicle's true state
                cols |= VEHICLE_COLUMNS
                equipped_only = False
        source = self.observer.columns
        if source:
            cols |= source
            equipped_only = False
        if self._trace_arg is not None:  # each sample counts the halting vehicles of every approach
            cols |= VEHICLE_COLUMNS
            equipped_only = False
        if not cols:
            return frozenset(), False
        return (None if cols >= VEHICLE_COLUMNS else frozenset(cols)), equipped_only

    def _batch_decision_groups(self) -> list[tuple[Callable, np.ndarray]]:
        """Junctions whose controller class offers ``decide_batch``, grouped by class.

        A batch decision reads every RSU map at once (``protocol.table``), so it
        is offered on the ``v2i`` source only; each group is (the class's
        ``decide_batch``, a mask over the junctions).
        """
        if not (self.batch_decisions and self.v2i_active):
            return []
        groups: dict[type, np.ndarray] = {}
        for k in np.flatnonzero(np.isfinite(self._intervals)).tolist():
            cls = type(self.controllers[k])
            # A controller may decline the batch (an Election under another reading).
            if getattr(cls, "decide_batch", None) is not None and getattr(self.controllers[k], "decide_batch", None):
                groups.setdefault(cls, np.zeros(len(self.controllers), bool))[k] = True
        return [(cls.decide_batch, mask) for cls, mask in groups.items()]

    # -- running -----------------------------------------------------------------
    @property
    def time(self) -> float:
        """s, current simulated time."""
        return float(self.traffic.time)

    def _open_trace(self) -> None:
        if self._trace is None and self._trace_arg is not None:
            if isinstance(self._trace_arg, (str, Path)):
                self._trace = open(self._trace_arg, "w", encoding="utf-8")
                self._own_trace = True
            else:
                self._trace = self._trace_arg
            self._record(trace_records.header(self))

    def _record(self, rec: dict[str, Any]) -> None:
        if self._trace is not None:
            self._trace.write(json.dumps(rec) + "\n")

    def _observe(self) -> None:
        """Hand the new vehicle states to whoever needs them; read none if nobody does.

        Reading every vehicle is the main cost of an external simulator (SUMO),
        so an open-loop run on a source that needs no vehicle reads nothing.
        """
        self._vs = None
        if not self._needs_states:
            return
        if self._read_kwargs:
            vs = self.traffic.vehicles(columns=self._read_columns, equipped_only=self._read_equipped)
        else:
            vs = self.traffic.vehicles()
        # Kept for vehicles() (the trace, the perfect source, a user) only if nothing was left out.
        full = not self._read_kwargs or (self._read_columns is None and not self._read_equipped)
        self._vs = vs if full else None
        if self.v2i_active:
            t = self.time
            self.protocol.observe(vs, t)
            self._radio_due = (vs, t)
            if not self._overlapped:
                self._update_radio()
        self.observer.update(vs, self.time)

    def _update_radio(self) -> None:
        """The radio's positions update from the states observed last, if not done yet.

        A backend that steps during the ticks (``overlaps_ticks``) has it done
        after the next step has started, so that the two run side by side:
        nothing between (the lights shown, the trace's sample) reads the
        radio, and :meth:`result` and :meth:`close` do it first.
        """
        due = self._radio_due
        if due is None:
            return
        self._radio_due = None
        vs, t = due
        eq = vs.equipped
        ids, xy = vs.id[eq].astype(np.int64) + VEHICLE_BASE, np.column_stack([vs.x[eq], vs.y[eq]])
        if self.security is not None:  # the attackers' invented identities are radio nodes too
            self.security.observe(vs, t)
            extra_ids, extra_xy = self.security.nodes()
            ids, xy = np.concatenate([ids, extra_ids]), np.concatenate([xy, extra_xy])
        self.comm.update_positions(ids, xy, t)

    def vehicles(self):
        """The vehicles in the network now, every column (read from the traffic backend if not yet this step)."""
        if self._vs is None:
            self._vs = self.traffic.vehicles()
        return self._vs

    def _advance_heads(self, t: float) -> None:
        bank = self._heads_due
        if bank.earliest() > t + 1e-9:  # the heads' own tolerance
            return  # no head's transition has come: most calls
        traced = self._trace is not None  # without a trace the colours of each transition are not needed
        for k in (bank.due <= t + 1e-9).nonzero()[0].tolist():
            h = self.heads[k]
            changes = h.advance(t, colours=traced)
            if changes:
                self._head_changed.add(k)
            if not traced or self._native[k]:
                continue  # a light the backend runs: its trace records what the backend shows (_record_native_signals)
            for tc, colors in changes:
                self._record({"kind": "signal", "t": round(tc, 9), "junction": h.junction.id, "state": colors})

    def _show_signals(self, t: float) -> None:
        # A head's colours change only at its transitions (advance), so only those heads are looked at.
        if not self._head_changed:
            return
        changed = sorted(self._head_changed)  # junction order, as the trace records them
        self._head_changed.clear()
        for k in changed:
            h = self.heads[k]
            colors = h.colors(t)
            links = h.link_state(t)
            if (colors, links) != self._shown[k]:
                if self._shown[k] is None and not self._native[k]:
                    self._record({"kind": "signal", "t": t, "junction": h.junction.id, "state": colors})
                if self._native[k]:
                    pass  # the backend runs the light's own program
                elif links is None:
                    self.traffic.set_signal(h.junction.id, colors)
                else:
                    self.traffic.set_signal(h.junction.id, colors, links=links)
                self._shown[k] = (colors, links)

    def step(self) -> None:
        """Advance the run by one traffic step."""
        if self._closed:
            raise V2IError("the simulation is closed")
        w0 = _time.perf_counter()
        self._open_trace()
        t0 = self.time
        dt = self.scenario.step_length
        self._advance_heads(t0)
        self._show_signals(t0)
        if self._native_idx:
            self._read_native_signals(t0)
        # The ticks of [t0, t0 + dt) read the states observed at t0, never the traffic backend, and the
        # lights the step shows are set above: a backend that steps meanwhile (v2i.traffic.process)
        # starts its step first, the others step after the ticks, to the same result.
        overlapped = self._overlapped
        if overlapped:
            self._traffic_step(dt, t0)
            self._update_radio()
        while self._tick_index * self.tick < t0 + dt - _EPS:
            tau = self._tick_index * self.tick
            if tau >= t0 - _EPS:
                self._app_tick(tau)
            self._tick_index += 1
        if not overlapped:
            self._traffic_step(dt, t0)
        self._observe()
        if self._trace is not None:
            self._record(trace_records.sample(self))
        self._wall += _time.perf_counter() - w0

    def _traffic_step(self, dt: float, t0: float) -> None:
        try:
            self.traffic.step(dt)
        except V2IError:
            raise
        except Exception as e:  # a backend's own failure: name the time
            raise SimulationError(
                f"traffic backend {getattr(self.traffic, 'name', '?')} failed at t={t0:g} s: {e}"
            ) from e

    def _read_native_signals(self, t: float) -> None:
        """The lights the backend runs itself as they are now (SUMO's state, read through libsumo).

        A green onset is counted where the state becomes a green phase (a green
        link and no yellow, as :func:`~v2i.scenarios.sumo_picture.program_phases`
        defines it) after a yellow or red state or another green state: the
        phase changes SUMO made, an actuated program's included. The trace
        records the approach colours when they change.
        """
        net = self.scenario.network
        for k in self._native_idx:
            junction = net.junctions[k]
            state = self.traffic.signal_state(junction.id)
            prev = self._native_state.get(k)
            if state != prev:
                self._native_state[k] = state
                if state_kind(state) == "g":
                    self._native_onsets[k].append(t)
            if self._trace is not None:
                colors = approach_colors(junction, state)
                if colors != self._native_shown.get(k):
                    self._native_shown[k] = colors
                    self._record({"kind": "signal", "t": t, "junction": junction.id, "state": colors})

    def _onsets(self, k: int) -> list[float]:
        """Green onset times (s) of junction ``k``: SUMO's own for a light it runs, else its head's."""
        return self._native_onsets[k] if k in self._native_onsets else self.heads[k].onsets

    def _pump(self, tau: float, rounds: int = 4) -> None:
        """Handle what the channel delivered by ``tau``, and the answers it causes at once.

        A backend whose ``next_due()`` is above ``tau`` has nothing to deliver or
        do by then (most calls): its ``advance`` is not called. The fault
        injector adds malformed messages of its own at its ``deliver``, so with
        faults every round asks the backend.
        """
        comm = self.comm
        if comm is not self._due_comm:  # the backend is looked at once (a benchmark may swap it)
            self._due_comm, self._next_due = comm, next_due_of(comm)
        next_due = self._next_due if self.faults is None else None
        for _ in range(rounds):
            if next_due is not None and tau < next_due():
                return
            d = comm.advance(tau)
            if self.faults is not None:
                d = self.faults.deliver(d, tau)
            if d.messages.size == 0 and d.events.size == 0:
                return
            if self.security is not None:
                d = self.security.deliver(d, self._radio, tau)
            self.protocol.receive(d, self._link, tau)
            self._apply_requests()

    def _apply_requests(self) -> None:
        """Hand the protocol's green requests to the signal heads (of junctions that decide)."""
        requests = self.protocol.take_requests()
        if not requests:
            return
        phase_of, takes, heads = self._request_phase, self._takes_requests, self.heads
        for j, edge, t in requests:
            if takes[j]:
                phase = phase_of.get((j, edge))  # None: not one of the junction's approaches
                if phase is not None:
                    h = heads[j]
                    # Most requests change nothing (a clearance running, or the state asked for running
                    # with nothing pending: SignalHead.request returns at once): no call for those.
                    if h.target is None and (phase != h.phase or h.pending is not None):
                        h.request(phase, t)

    def _app_tick(self, tau: float) -> None:
        v2i = self.v2i_active
        if self.faults is not None:
            self._update_faults(tau)
        if v2i:
            self._pump(tau)
            self.protocol.tick(self._link, tau)
            if self.security is not None:
                self.security.tick(self._radio, tau)
            self._pump(tau)
        self._advance_heads(tau)
        due = (self.next_decide <= tau + _EPS).nonzero()[0]
        if due.size:
            elect_j, elect_v = self._decide_due(due, tau)
            if elect_j.size:  # one batch of elections for all junctions, carried out by the protocol
                self.protocol.elected(self._link, elect_j, elect_v, tau)
                self._apply_requests()
            self.next_decide[due] += self._intervals[due]
            if v2i:
                self._pump(tau)
            self._advance_heads(tau)

    def _decide_due(self, due: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """Decisions of the junctions ``due`` at ``tau``; returns the elections to carry out (junctions, vehicles).

        Junctions whose controller class offers ``decide_batch`` are decided in
        one call per class; the others through each controller's ``decide``.
        """
        elect_j: list = []  # junction indices, or arrays of them (a batch's), in decision order
        elect_v: list = []
        groups, rest = self._decide_plan(due)
        if groups:
            table = self.protocol.table(tau)
            for decide_batch, sel, controllers in groups:
                elect, phase = decide_batch(controllers, sel, table, tau)
                if self._trace is not None:  # each election is a record
                    for j, v, ph in zip(sel.tolist(), elect.tolist(), phase.tolist()):
                        self._take(j, v if v >= 0 else None, ph if ph >= 0 else None, tau, elect_j, elect_v)
                    continue
                # What _take does, for all at once: a batch runs on the v2i source, so an election
                # goes to the protocol; a phase without one goes to the head.
                won = elect >= 0
                n_won = np.count_nonzero(won)
                if n_won:
                    self.elections += n_won
                    elect_j.append(sel[won])
                    elect_v.append(elect[won])
                if n_won < sel.size:
                    other = ~won & (phase >= 0)
                    for j, ph in zip(sel[other].tolist(), phase[other].tolist()):
                        self.heads[j].request(ph, tau)
        for j in rest:
            decision = self.controllers[j].decide(self._view(j, tau), tau)
            if decision is not None:
                self._take(j, decision.elect, decision.phase, tau, elect_j, elect_v)
        if len(elect_j) == 1 and isinstance(elect_j[0], np.ndarray):
            return elect_j[0], elect_v[0]
        if not elect_j:
            return _NO_ELECTIONS, _NO_ELECTIONS
        return _column(elect_j), _column(elect_v)

    def _decide_plan(self, due: np.ndarray) -> tuple[list, list[int]]:
        """The batches of the junctions ``due`` (a class's ``decide_batch``, its junctions, their controllers) and the rest.

        The same junctions decide together at every interval, so the plan of
        each set of due junctions is kept (a few sets in a run; at most 64).
        """
        key = due.tobytes()
        plan = self._decide_plans.get(key)
        if plan is None:
            groups, rest = [], due
            for decide_batch, mask in self._batch_groups:
                sel = due[mask[due]]
                if sel.size:
                    rest = rest[~mask[rest]]
                    groups.append((decide_batch, sel, [self.controllers[j] for j in sel.tolist()]))
            if len(self._decide_plans) >= 64:
                self._decide_plans.clear()
            plan = self._decide_plans[key] = (groups, rest.tolist())
        return plan

    def _view(self, j: int, tau: float) -> JunctionView:
        h = self.heads[j]
        if self.source == "perfect":
            known, sync = self.perfect.known_vehicles(j, self.vehicles()), True
        elif self.source == "v2i":
            known, sync = self.protocol.known_vehicles(j, tau), self.protocol.synchronised(j, tau)
        else:  # detectors and none identify no vehicle
            known, sync = KnownVehicles.empty(), True
        return JunctionView(
            junction=h.junction,
            t=tau,
            phase=h.phase,
            phase_age=h.age(tau),
            in_clearance=h.in_clearance,
            next_phase=h.target,
            vehicles=known,
            synchronised=sync,
            source=self.source,
            **self.observer.fields(j, known),
        )

    def view(self, junction: int) -> JunctionView:
        """What junction ``junction`` (index in ``network.junctions``) sees now, from the run's source."""
        return self._view(junction, self.time)

    def act(self, junction: int, decision: Decision) -> None:
        """Apply a decision taken outside the loop (an agent's) at the current time.

        The signal head applies it under its timing rules, exactly as a
        controller's decision; only ``Decision(phase=k)`` is accepted.
        """
        head = self.heads[junction]
        if decision.elect is not None or decision.phase is None or not 0 <= decision.phase < head.n:
            raise ConfigError(
                f"junction {head.junction.id!r}: expected Decision(phase=k) with k in 0..{head.n - 1}, got {decision!r}"
            )
        self._advance_heads(self.time)
        head.request(int(decision.phase), self.time)

    def _take(
        self, j: int, elect: int | None, phase: int | None, tau: float, elect_j: list[int], elect_v: list[int]
    ) -> None:
        """Apply junction ``j``'s decision: an election goes to the protocol (``v2i``), a phase to the head."""
        if elect is not None:
            self.elections += 1
            self._record(
                {
                    "kind": "election",
                    "t": tau,
                    "junction": self.heads[j].junction.id,
                    "vehicle": int(elect),
                    "phase": phase,
                }
            )
            if self.source == "v2i":
                elect_j.append(j)
                elect_v.append(int(elect))
                return
            if phase is not None:  # ground truth: no message, the request is immediate
                self.heads[j].request(phase, tau)
        elif phase is not None:
            self.heads[j].request(phase, tau)

    def run(self, progress: Callable[[float, float], None] | None = None) -> Result:
        """Run to ``scenario.duration`` and return the indicators.

        Parameters
        ----------
        progress : callable, optional
            Called as ``progress(t, duration)`` after each step.
        """
        if self._closed:
            raise V2IError(
                "this Simulation has run already: run() closes it (its traffic backend is stopped). "
                "Build a new Simulation to run again; the same arguments and seed give the same result"
            )
        try:
            while self.time < self.scenario.duration - _EPS:
                self.step()
                if progress is not None:
                    progress(self.time, self.scenario.duration)
            return self.result()
        finally:
            self.close()

    def close(self) -> None:
        """Keep the trip log, release the backends and close the trace; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._update_radio()
            # Keep the per-trip times: they are what a user inspects after a run.
            self.trip_log = self.traffic.trip_log()
            self.traffic.close()
        finally:
            if self._trace is not None:
                if self.faults is not None:
                    for rec in self.faults.closing_records(self.time):
                        self._record(rec)
                if self._own_trace:
                    self._trace.close()

    # -- indicators --------------------------------------------------------------
    def result(self) -> Result:
        """Indicators at the current time (defined in docs/indicators.md)."""
        self._update_radio()
        return Result(
            scenario=self.scenario.name,
            traffic=_name(self.traffic),
            comm=_name(self.comm),
            controller=self.controller_name,
            source=self.source,
            seed=self.seed,
            duration=float(self.time),
            penetration=float(self.scenario.penetration),
            equipped_junctions=int(self.equipped_idx.size),
            junctions=len(self.heads),
            **self._traffic_indicators(),
            **self._comm_indicators(),
            wall_time_s=self._wall,
            protocol=_name(self.protocol),
            protocol_extra=dict(self.protocol.stats()) if self.v2i_active else {},
            faults=self._fault_counts(),
            readings={name: getattr(self.params, name) for name in READINGS},
            preset=self.parts.preset,
            **self._security_indicators(),
        )

    def _security_indicators(self) -> dict[str, Any]:
        """The attack, the defences and what the RSUs rejected (docs/security.md)."""
        spec = self.parts.security
        sec = self.security
        return dict(
            attack=spec.attack if spec is not None else None,
            defence=list(spec.defences) if spec is not None else [],
            rejected=sec.rejected_counts() if sec is not None else {},
            attack_extra=sec.stats() if sec is not None else {},
        )

    def _fault_counts(self) -> dict[str, Any]:
        """The fault counters (docs/faults.md): the injector's, and the messages the RSUs rejected."""
        out: dict[str, Any] = self.faults.counts_at(self.time) if self.faults is not None else {}
        rejected = getattr(self.protocol, "malformed_rejected", None)
        if rejected is not None and self.v2i_active:
            out.update(rejected())
        return out

    def _traffic_indicators(self) -> dict[str, Any]:
        """Counts, travel times and action intervals (None where nothing was measured)."""
        c = self.traffic.counts()
        log = self.traffic.trip_log()
        done = ~np.isnan(log.arrived)
        eq = self.trips.equipped
        ins = ~np.isnan(log.inserted)
        return dict(
            inserted=c.inserted,
            ended=c.ended,
            running=c.running,
            waiting=c.waiting,
            ended_ratio=(c.ended / c.inserted) if c.inserted else None,
            mean_travel_time=mean_or_none(log.arrived[done] - log.inserted[done]),
            mean_travel_time_equipped=mean_or_none(log.arrived[done & eq] - log.inserted[done & eq]),
            mean_travel_time_unequipped=mean_or_none(log.arrived[done & ~eq] - log.inserted[done & ~eq]),
            mean_insertion_delay=mean_or_none(log.inserted[ins] - self.trips.depart[ins]),
            mean_action_interval=action_interval([self._onsets(k) for k in range(len(self.heads))]),
            mean_action_interval_equipped=action_interval([self._onsets(int(k)) for k in self.equipped_idx]),
        )

    def _comm_indicators(self) -> dict[str, Any]:
        """Message counts and the TCP indicators (None on a run without TCP)."""
        st = self.comm.stats()
        T = max(self.time, _EPS)
        tcp_any = st.tcp_sent > 0
        return dict(
            tcp_delay_mean=(st.tcp_delay_sum / st.tcp_delivered) if st.tcp_delivered else None,
            rsu_throughput_bps=(8 * st.tcp_bytes_received_by_rsus / T) if tcp_any else None,
            app_data_rate_bps=(8 * st.tcp_bytes_sent_by_vehicles / T) if tcp_any else None,
            messages_sent=st.udp_sent + st.tcp_sent,
            messages_delivered=st.udp_received + st.tcp_delivered,
            tcp_delivery_ratio=(st.tcp_delivered / st.tcp_sent) if tcp_any else None,
            connections_opened=st.connections_opened,
            connections_established=st.connections_established,
            comm_extra=dict(st.extra),
            # Settings the traffic backend chose that the run description does not show (SUMO's vehicle type).
            traffic_extra=dict(getattr(self.traffic, "describe", dict)()),
        )


_NO_ELECTIONS = np.zeros(0, np.int64)


def protocol_reads(protocol: Any) -> frozenset[str] | None:
    """The vehicle columns a V2I protocol reads in ``observe``: its ``reads``, None (all) if it does not say.

    A protocol says so with a ``reads`` attribute (a set of names of
    :data:`~v2i.traffic.base.VEHICLE_COLUMNS`, or None for all) defined by
    its own class: a subclass that does not define it again may read more
    than its parent (its own ``observe``), so it counts as reading all, as a
    controller's ``reads`` does (:func:`v2i.control.sources.view_reads`).

    Raises
    ------
    ConfigError
        Where ``reads`` names a column that does not exist.
    """
    reads = getattr(protocol, "reads", None) if "reads" in vars(type(protocol)) else None
    if reads is None:
        return None
    reads = frozenset(reads)
    unknown = sorted(reads - VEHICLE_COLUMNS)
    if unknown:
        raise ConfigError(
            f"protocol {_name(protocol)!r} reads unknown vehicle column(s) {unknown} "
            f"(columns: {', '.join(sorted(VEHICLE_COLUMNS))})"
        )
    return reads


def next_due_of(comm: Any):
    """``comm.next_due`` when it speaks for ``comm.advance``, else None (every ``advance`` is called).

    The bound is optional (:class:`~v2i.comm.base.CommBackend`). It is trusted
    only where the class, or the instance, that defines ``advance`` defines
    ``next_due`` too: a subclass or a wrapper that changes ``advance`` (losses
    drawn per call, a recorder) without its own bound gets every call.
    """
    f = getattr(comm, "next_due", None)
    if not callable(f):
        return None
    own = getattr(comm, "__dict__", {})
    if "advance" in own or "next_due" in own:
        return f if "advance" in own and "next_due" in own else None
    mro = type(comm).__mro__
    advance_at = next((c for c in mro if "advance" in vars(c)), None)
    bound_at = next((c for c in mro if "next_due" in vars(c)), None)
    return f if advance_at is bound_at else None


def _column(parts: list) -> np.ndarray:
    """The int64 column of ``parts`` (ints, or arrays of them), in order."""
    return np.concatenate([np.atleast_1d(np.asarray(p, np.int64)) for p in parts])


def _name(part) -> str:
    """Registry name of a part (its class name if it has none)."""
    return getattr(part, "name", type(part).__name__)
