"""A gymnasium.Env over the Simulation: an agent chooses the phases of the lights.

The agent replaces the controller of every junction of the scenario (all are
equipped). Every ``action_interval`` seconds it gives, per junction, the phase
it wants green; the junction's :class:`~v2i.control.signal.SignalHead`
applies it under the same rules as any controller's decision: not before
``min_green`` is served, never beyond ``max_green`` (the head then switches
to the next phase by itself), always through yellow (and all-red). Asking for
the current phase holds it.

Observation (float32), per junction: for each approach the vehicle count and
the halting count within ``far`` m of the stop line, as the chosen
information source knows them (``perfect``, ``detectors`` or ``v2i``: the
same :class:`~v2i.control.base.JunctionView` a controller gets), then the
current phase one-hot, the age of the current state (s) and 1.0 during a
clearance. ``v2i/SingleJunction-v0`` gives that vector; ``v2i/Grid-v0`` an
array of one row per junction.

Reward, summed over the traffic steps of one action, always from ground
truth on the junctions' incoming edges (it is the researcher's measure, not
what the agent sees):

* ``waiting``: minus the halting vehicles times the step (veh*s);
* ``delay``: minus the sum of ``(1 - speed / speed limit)`` times the step,
  i.e. the seconds lost against free flow;
* ``pressure``: minus, per junction, ``|halting on incoming - halting on
  outgoing edges|`` times the step (PressLight's pressure, Wei et al. 2019).

Episodes end by truncation at the scenario's duration (a time limit, in
Gymnasium's terms); they never terminate. The API is Gymnasium's
``reset(seed=, options=) -> (obs, info)`` and ``step(action) -> (obs, reward,
terminated, truncated, info)``; ``reset(seed=s)`` seeds the Simulation from
``self.np_random``, so the same seed gives the same episode.
"""

from __future__ import annotations

import math
from typing import Any

import attrs
import gymnasium
import numpy as np
from gymnasium import spaces

from .. import validate as v
from ..control.base import Decision, JunctionView, Zones, green_timing
from ..errors import ConfigError, V2IError
from ..params import V2IParams
from ..resolve import check
from ..scenario import Scenario
from ..simulation import Simulation
from ..viz.gym_render import has_display

#: m, below any backend's jam spacing (7.5 m in the automaton and in SUMO's
#: defaults, 5 m car + 2.5 m gap): bounds the vehicles an edge can hold.
_MIN_SPACING = 5.0

REWARDS = ("waiting", "delay", "pressure")


@attrs.frozen(kw_only=True)
class EnvConfig:
    """Parameters of :class:`V2IEnv`.

    Attributes
    ----------
    source : str
        Information source of the observation: ``perfect``, ``detectors`` or ``v2i``.
    reward : str
        ``waiting``, ``delay`` or ``pressure`` (see the module docstring).
    action_interval : float
        s between two actions (a whole number of traffic steps).
    min_green, max_green : float
        s, the rules the signal heads enforce on the agent's choices.
    far : float
        m, observation zone upstream of each stop line.
    traffic, comm : str
        Backend names.
    traffic_options, comm_options : mapping
        Constructor arguments of the named backends, as ``Simulation`` takes
        them (``traffic_options={"process": True}`` runs SUMO in its own
        process, docs/performance.md); each is checked when the environment
        is made.
    """

    source: str = attrs.field(default="perfect", validator=v.one_of("perfect", "detectors", "v2i"))
    reward: str = attrs.field(default="waiting", validator=v.one_of(*REWARDS))
    action_interval: float = attrs.field(default=5.0, validator=v.positive)  # s
    min_green: float = attrs.field(default=10.0, validator=v.positive)  # s
    max_green: float = attrs.field(default=60.0, validator=v.positive)  # s
    far: float = attrs.field(default=100.0, validator=v.positive)  # m
    traffic: str = "ca"
    comm: str = "ideal"
    traffic_options: dict = attrs.field(factory=dict, converter=dict, hash=False)
    comm_options: dict = attrs.field(factory=dict, converter=dict, hash=False)

    def __attrs_post_init__(self) -> None:
        if self.max_green < self.min_green:
            raise ConfigError(f"max_green must be >= min_green ({self.min_green:g} s), got {self.max_green!r}")


class AgentController:
    """Placeholder controller of the agent's junctions: never decides, holds the timing rules and zones."""

    name = "agent"
    interval = math.inf
    sources = frozenset({"perfect", "detectors", "v2i"})
    default_source = "perfect"

    def __init__(self, junction, params: V2IParams, *, min_green: float, max_green: float, far: float) -> None:
        self.junction = junction
        self.timing = green_timing(junction, min_green, max_green, params.yellow_duration, params.all_red_duration)
        self.zones = Zones(near=min(40.0, far), far=far)

    def decide(self, view: JunctionView, t: float) -> Decision | None:
        """None: the agent's action is applied through ``Simulation.act``, not here."""
        return None


class V2IEnv(gymnasium.Env):
    """An agent controls every light of ``scenario`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        Every junction is made equipped (the agent drives them all).
    single : bool
        One junction: ``Discrete`` actions and a flat observation. Otherwise
        ``MultiDiscrete`` actions and one observation row per junction.
    params : V2IParams, optional
        Radio and map parameters, and the clearance times.
    **config
        Fields of :class:`EnvConfig`.
    """

    #: ``human`` only where a display exists (a window needs one).
    metadata = {"render_modes": ["rgb_array", "human"] if has_display() else ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        scenario: Scenario,
        *,
        single: bool = False,
        params: V2IParams | None = None,
        render_mode: str | None = None,
        **config: Any,
    ) -> None:
        from ..viz.gym_render import EnvRenderer, check_mode

        check_mode(render_mode)
        self.render_mode = render_mode
        self._renderer = EnvRenderer(render_mode) if render_mode is not None else None
        self.config = EnvConfig(**config)
        net = scenario.network
        self.scenario = attrs.evolve(scenario, equipped_junctions=frozenset(j.id for j in net.junctions))
        self.params = params or V2IParams()
        self.single = single
        if single and len(net.junctions) != 1:
            raise ConfigError(f"single=True needs a one-junction scenario, got {len(net.junctions)} junctions")
        steps = self.config.action_interval / scenario.step_length
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ConfigError(
                f"action_interval must be a whole number of traffic steps ({scenario.step_length:g} s), "
                f"got {self.config.action_interval!r}"
            )
        self._steps = int(round(steps))
        self.junction_ids = tuple(j.id for j in net.junctions)
        n_phases = [len(j.phases) for j in net.junctions]
        n_in = max(len(j.incoming) for j in net.junctions)
        self._n_in, self._n_ph = n_in, max(n_phases)
        width = 2 * n_in + self._n_ph + 2
        high = np.zeros((len(net.junctions), width), np.float32)
        for k, j in enumerate(net.junctions):
            for a, e in enumerate(j.incoming):
                cap = min(net.edge(e).length, self.config.far) / _MIN_SPACING + 1.0
                high[k, 2 * a : 2 * a + 2] = math.ceil(cap)
        high[:, 2 * n_in : 2 * n_in + self._n_ph] = 1.0
        high[:, -2] = self.config.max_green + self.params.yellow_duration + self.params.all_red_duration
        high[:, -1] = 1.0
        self._high = high
        if single:
            self.action_space = spaces.Discrete(n_phases[0])
            self.observation_space = spaces.Box(0.0, high[0], dtype=np.float32)
        else:
            self.action_space = spaces.MultiDiscrete(np.array(n_phases))
            self.observation_space = spaces.Box(0.0, high, dtype=np.float32)
        # ground-truth incidence for the rewards
        idx = net.edge_index
        n_e = len(net.edges)
        self._a_in = np.zeros((len(net.junctions), n_e))
        self._a_out = np.zeros((len(net.junctions), n_e))
        for k, j in enumerate(net.junctions):
            self._a_in[k, [idx[e] for e in j.incoming]] = 1.0
            self._a_out[k, [idx[e] for e in j.outgoing]] = 1.0
        self._incoming = self._a_in.any(axis=0)
        self._limit = np.array([e.speed_limit for e in net.edges])
        self.sim: Simulation | None = None
        self._halt = Zones().halt_speed
        # The backends and their options are checked now, as every episode's Simulation would check them.
        check(scenario=self.scenario, **self._run())

    def _run(self) -> dict[str, Any]:
        """The keyword arguments of every episode's Simulation but the seed and the trace."""
        c = self.config
        return {
            "traffic": c.traffic,
            "comm": c.comm,
            "controller": AgentController,
            "source": c.source,
            "params": self.params,
            "controller_options": {"min_green": c.min_green, "max_green": c.max_green, "far": c.far},
            "traffic_options": c.traffic_options,
            "comm_options": c.comm_options,
        }

    # -- gymnasium API ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start a new episode; return ``(observation, info)``.

        ``seed`` seeds ``self.np_random``, which draws the Simulation's seed, so
        the same seed gives the same episode; ``options`` is unused.
        """
        super().reset(seed=seed)
        if self.sim is not None:  # the drawing (and a human window) stays across episodes
            self.sim.close()
            self.sim = None
        run_seed = int(self.np_random.integers(0, 2**31 - 1))
        trace = self._renderer.new_episode() if self._renderer is not None else None
        self.sim = Simulation(self.scenario, seed=run_seed, trace=trace, **self._run())
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info()

    def step(self, action):
        """Apply ``action`` (a phase index per junction) for ``action_interval`` s of traffic.

        Returns ``(observation, reward, terminated, truncated, info)``: the
        reward is summed over the traffic steps (veh*s for ``waiting``, s for
        ``delay``; see the module docstring); ``truncated`` at the scenario's
        duration, never ``terminated``.
        """
        if self.sim is None:
            raise V2IError("call reset() before step()")
        if self.sim.time >= self.scenario.duration - 1e-9:
            raise V2IError("the episode is over (truncated at the scenario's duration); call reset()")
        if not self.action_space.contains(action):
            raise ConfigError(
                f"action {action!r} is outside the action space {self.action_space} "
                f"(a phase index per junction of {', '.join(self.junction_ids)})"
            )
        phases = [int(action)] if self.single else [int(a) for a in np.asarray(action)]
        for k, ph in enumerate(phases):
            self.sim.act(k, Decision(phase=ph))
        reward = 0.0
        for _ in range(self._steps):
            self.sim.step()
            reward += self._reward() * self.scenario.step_length
            if self.sim.time >= self.scenario.duration - 1e-9:
                break
        truncated = bool(self.sim.time >= self.scenario.duration - 1e-9)
        if self.render_mode == "human":
            self.render()
        return self._obs(), float(reward), False, truncated, self._info()

    def render(self):
        """The scene now as an (H, W, 3) uint8 array (``rgb_array``), or shown in a window (``human``).

        Drawn by :mod:`v2i.viz` (roads, vehicles equipped / unequipped /
        elected, the lights, the RSU links); ``None`` without a render mode.
        """
        if self._renderer is None:
            return None
        if self.sim is None:
            raise V2IError("call reset() before render()")
        img = self._renderer.draw(self.sim)
        return img if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        """Close the Simulation and the renderer; safe to call twice."""
        if self.sim is not None:
            self.sim.close()
            self.sim = None
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()

    # -- pieces ---------------------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        rows = np.zeros_like(self._high)
        n_in = self._n_in
        for k in range(len(self.junction_ids)):
            view = self.sim.view(k)
            na = len(view.junction.incoming)
            if view.count is not None:
                rows[k, 0 : 2 * na : 2] = view.count
                rows[k, 1 : 2 * na : 2] = view.queue
            rows[k, 2 * n_in + view.phase] = 1.0
            rows[k, -2] = view.phase_age
            rows[k, -1] = float(view.in_clearance)
        rows = np.clip(rows, 0.0, self._high)  # a fresh array each call (Gymnasium checks it is not reused)
        return rows[0] if self.single else rows

    def _reward(self) -> float:
        vs = self.sim.traffic.vehicles()
        on = vs.edge >= 0
        e = vs.edge[on].astype(np.int64)
        n_e = self._limit.size
        if self.config.reward == "delay":
            lost = np.clip(1.0 - vs.speed[on] / self._limit[e], 0.0, 1.0)
            return -float(np.sum(lost[self._incoming[e]]))
        halting = np.bincount(e[vs.speed[on] < self._halt], minlength=n_e).astype(float)
        if self.config.reward == "waiting":
            return -float(halting[self._incoming].sum())
        return -float(np.abs(self._a_in @ halting - self._a_out @ halting).sum())

    def _info(self) -> dict[str, Any]:
        c = self.sim.traffic.counts()
        return {"time": float(self.sim.time), "ended": int(c.ended), "running": int(c.running)}


class SingleJunctionEnv(V2IEnv):
    """``v2i/SingleJunction-v0``: the paper's single junction (docs/scenarios.md).

    Parameters
    ----------
    demand : float
        veh/h per approach.
    penetration : float
        Share of equipped vehicles (matters for the ``v2i`` source).
    duration : float
        s, episode length.
    **config
        Fields of :class:`EnvConfig`.
    """

    def __init__(
        self,
        demand: float = 600.0,
        penetration: float = 0.5,
        duration: float = 600.0,
        params: V2IParams | None = None,
        render_mode: str | None = None,
        **config: Any,
    ) -> None:
        from ..scenarios import single_junction

        super().__init__(
            single_junction(demand=demand, penetration=penetration, duration=duration),
            single=True,
            params=params,
            render_mode=render_mode,
            **config,
        )


class GridEnv(V2IEnv):
    """``v2i/Grid-v0``: the Manhattan grid (docs/scenarios.md), one action per junction.

    Parameters
    ----------
    penetration : float
        Share of equipped vehicles.
    duration : float
        s, episode length (1800 s in the paper).
    **config
        Fields of :class:`EnvConfig`.
    """

    def __init__(
        self,
        penetration: float = 0.5,
        duration: float = 1800.0,
        params: V2IParams | None = None,
        render_mode: str | None = None,
        **config: Any,
    ) -> None:
        from ..scenarios import manhattan_grid

        super().__init__(
            manhattan_grid(penetration=penetration, duration=duration),
            single=False,
            params=params,
            render_mode=render_mode,
            **config,
        )
