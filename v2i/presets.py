"""Named bundles of traffic-backend settings: ``--preset NAME``.

A preset stands for a set of ``traffic.X`` parameters (docs/configuration.md)
chosen for a reason written once, here and in the docs: ``paper2016`` is the
traffic simulation of the paper's era (SUMO 0.25-0.28, 2015-16), expressed
with today's options (docs/backends.md, "The paper's baseline").

A preset is resolved by :func:`v2i.resolve.resolve` like any other setting:
its parameters are the defaults of the run, a ``--param`` given explicitly
wins, and the preset's name is recorded in the run's configuration
(:class:`~v2i.config.RunConfig`, the store) and its :class:`~v2i.result.Result`.
A preset sets only physics of the traffic backends, never a parameter of a
controller or of the radio.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import attrs

from . import validate as v
from .errors import ConfigError


@attrs.frozen(kw_only=True)
class Preset:
    """A named set of traffic-backend parameters.

    Attributes
    ----------
    name : str
    summary : str
        One line: what the preset stands for.
    traffic : mapping
        Traffic backend name -> its parameters (``NAME`` of ``traffic.NAME``,
        groups as ``GROUP.FIELD``) -> value.
    """

    name: str
    summary: str
    traffic: Mapping[str, Mapping[str, Any]]


#: SUMO's defaults of 2015-16 (0.25-0.28) that differ from today's, with today's options.
#: Each is cited in docs/backends.md ("The paper's baseline"), with its measured effect.
_SUMO_2016: dict[str, Any] = {
    # Driver type: no speed deviation (0.1 since 1.0; v2i's default already),
    # and braking bounded by decel (emergencyDecel came with 0.32-1.0, 9 m/s²).
    "vehicle_type.speed_dev": 0.0,
    "vehicle_type.emergency_decel": 4.5,
    # Junction geometry of netconvert before 1.0: no turn-speed cap, 1.5 m corners.
    "net.limit_turn_speed": -1.0,
    "net.junction_radius": 1.5,
    "net.corner_detail": 0,
    # Routing at insertion: exponential averaging of edge speeds (weight 0.5),
    # waiting vehicles re-routed every second (pre-period 1 s before 1.0).
    "routing.adaptation_weight": 0.5,
    "routing.pre_period": 1.0,
    # Teleporting after 300 s of standing, and impatience tied to it (before 0.30).
    "time_to_teleport": 300.0,
    "time_to_impatience": 300.0,
}

#: The automaton under the same preset. It has already what the settings above give
#: SUMO (no speed deviation, no turn-speed cap, braking at 4.5 m/s², routing on the current
#: travel times, no teleporting). Its driver imperfection, the one parameter without a
#: SUMO value to copy (SUMO's ``sigma`` acts differently), is fitted on the fixed-cycle
#: grid baseline alone to SUMO's under ``_SUMO_2016`` (docs/backends.md, "The automaton
#: under the preset"); no controller or radio parameter was looked at.
_CA_2016: dict[str, Any] = {"dawdle_prob": 0.18}

PRESETS: dict[str, Preset] = {
    "paper2016": Preset(
        name="paper2016",
        summary="the traffic simulation of the paper's era: SUMO 0.25-0.28 defaults (docs/backends.md)",
        traffic={"sumo": _SUMO_2016, "ca": _CA_2016},
    ),
}


def check_preset(name: Any) -> str | None:
    """The preset's name, checked (None: no preset).

    Raises
    ------
    ConfigError
        Not a string, or not a preset (with the closest name).
    """
    if name is None:
        return None
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f"preset must be a preset name ({', '.join(PRESETS)}) or None, got {name!r}")
    name = name.strip()
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r} (presets: {', '.join(PRESETS)}){v.did_you_mean(name, PRESETS)}")
    return name


def preset_traffic_params(name: str | None, traffic: str) -> dict[str, Any]:
    """The preset's parameters of traffic backend ``traffic`` (``traffic.X`` names without the prefix).

    Raises
    ------
    ConfigError
        An unknown preset, or one that has no settings for ``traffic``.
    """
    name = check_preset(name)
    if name is None:
        return {}
    preset = PRESETS[name]
    if traffic not in preset.traffic:
        raise ConfigError(
            f"preset {name!r} has no settings for traffic backend {traffic!r} "
            f"(it has settings for: {', '.join(preset.traffic)})"
        )
    return dict(preset.traffic[traffic])


__all__ = ["PRESETS", "Preset", "check_preset", "preset_traffic_params"]
