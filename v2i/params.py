"""Parameters of the V2I protocol, the election controller and the radio.

Defaults are the paper's Table II (docs/model.md, section "Default parameters"). Every field carries its unit
in the comment and a validator; bad values fail at construction with a
:class:`~v2i.errors.ConfigError` naming the parameter, the value and the rule.
Use :func:`attrs.evolve` (which re-runs the validators) to make variants.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import attrs

from . import validate as v
from .convert import from_text
from .errors import ConfigError
from .validate import checked_init, did_you_mean

#: The election's open readings (docs/model.md, "Readings of the algorithm"):
#: parameter name -> its values, today's behaviour (the default) first.
READINGS: dict[str, tuple[str, ...]] = {
    "priority_clock": ("program", "offset", "restart"),
    "lead": ("approaching", "closest", "within_d_min"),
    "map_sync": ("all", "approach", "none"),
    "on_failure": ("keep", "program"),
}


def reading_defaults() -> dict[str, str]:
    """Today's reading of each open point of the algorithm (name -> default value)."""
    return {name: values[0] for name, values in READINGS.items()}


@checked_init
@attrs.frozen(kw_only=True)
class V2IParams:
    """Protocol, control and radio parameters of one run.

    Attributes
    ----------
    position_send_interval : float
        s, period of a vehicle's position reports over TCP.
    report_phase : str
        When a vehicle's report clock starts once its connection is open:
        ``"random"`` (default) at a phase drawn uniformly in
        ``[0, position_send_interval)`` per connection from the seed, so
        vehicles report on independent clocks; ``"tick"`` at the application
        tick that learns of the connection, which puts every vehicle's
        reports in the same millisecond of each interval (a burst the
        event-level radio model turns into collisions; see docs/backends.md).
    beacon_interval : float
        s, period of an RSU's UDP advertisement.
    election_interval : float
        s, period of the election at an RSU (and retry delay after a failed one).
    cycle_duration : float
        s, cycle of the open-loop program; priority alternates every half cycle.
    max_state_duration : float
        s, a light state (green onset to next green onset) held this long is
        switched automatically.
    min_state_duration : float
        s, a light state is held at least this long before a request switches it.
    yellow_duration : float
        s, yellow between a green and the next state's green.
    all_red_duration : float
        s, all-red clearance after the yellow (0 = none).
    map_timeout : float
        s, the RSU map is synchronised when every vehicle in it was heard within
        this time.
    map_length : float
        s, map records not refreshed within this time are dropped (both sides).
    d_min : float
        m, distance under which a challenger may take the green (Algorithm 1).
    alpha : float
        Factor (> 1) on ``d_min`` beyond which the priority lead is "far".
    connect_distance : float
        m, a vehicle connects to its elected RSU only within this distance
        (inf: as soon as it is heard and elected).
    disconnect_distance : float
        m, a vehicle that has passed the junction disconnects once this far
        from it.
    payload_bytes : int
        B, application payload of a position report (and of every V2I message).
    tx_power_dbm : float
        dBm, transmit power of every radio.
    sensitivity_dbm : float
        dBm, receiver sensitivity (frames weaker than this are not decoded).
    frequency_hz : float
        Hz, carrier (5.890 GHz: an 802.11p service channel).
    bandwidth_hz : float
        Hz, channel width (10 MHz).
    data_rate_bps : float
        bit/s, PHY rate of data frames (27 Mbit/s).
    priority_clock : str
        Reading of the election's priority clock (docs/model.md, "Readings of
        the algorithm"): ``"program"`` (default) alternates on the open-loop
        program's clock from t = 0; ``"offset"`` on that clock shifted by a
        per-junction offset drawn from the seed; ``"restart"`` restarts it at
        every green onset, so the approach that has been red has priority.
    lead : str
        Reading of "lead vehicle": ``"approaching"`` (default) the closest
        vehicle not yet past the stop line; ``"closest"`` the closest vehicle
        of the approach whether approaching or leaving; ``"within_d_min"`` the
        closest approaching vehicle nearer than ``d_min``, none otherwise.
    map_sync : str
        Reading of "synchronised map": ``"all"`` (default) every vehicle of
        the map heard within ``map_timeout``; ``"approach"`` per approach (an
        approach with a vehicle not heard in time has no lead); ``"none"`` the
        election never waits.
    on_failure : str
        Reading of a failed election (no vehicle elected): ``"keep"``
        (default) the light keeps its state; ``"program"`` the RSU requests
        the phase of the open-loop program at that time.
    """

    position_send_interval: float = attrs.field(default=0.5, validator=v.positive)  # s
    beacon_interval: float = attrs.field(default=0.5, validator=v.positive)  # s
    election_interval: float = attrs.field(default=0.5, validator=v.positive)  # s
    cycle_duration: float = attrs.field(default=90.0, validator=v.positive)  # s
    max_state_duration: float = attrs.field(default=45.0, validator=v.positive)  # s
    min_state_duration: float = attrs.field(default=8.0, validator=v.positive)  # s
    yellow_duration: float = attrs.field(default=3.0, validator=v.non_negative)  # s
    all_red_duration: float = attrs.field(default=0.0, validator=v.non_negative)  # s
    map_timeout: float = attrs.field(default=2.0, validator=v.positive)  # s
    map_length: float = attrs.field(default=5.0, validator=v.positive)  # s
    d_min: float = attrs.field(default=100.0, validator=v.positive)  # m
    alpha: float = attrs.field(default=2.0, validator=v.greater_than(1.0))
    connect_distance: float = attrs.field(default=math.inf, validator=v.positive_or_inf)  # m
    disconnect_distance: float = attrs.field(default=20.0, validator=v.non_negative)  # m
    payload_bytes: int = attrs.field(default=30, validator=v.positive_int)  # B
    report_phase: str = attrs.field(default="random", validator=v.one_of("random", "tick"))
    tx_power_dbm: float = attrs.field(default=0.0, validator=v.finite)  # dBm
    sensitivity_dbm: float = attrs.field(default=-89.0, validator=v.finite)  # dBm
    frequency_hz: float = attrs.field(default=5.890e9, validator=v.positive)  # Hz
    bandwidth_hz: float = attrs.field(default=10e6, validator=v.positive)  # Hz
    data_rate_bps: float = attrs.field(default=27e6, validator=v.positive)  # bit/s
    priority_clock: str = attrs.field(default="program", validator=v.one_of(*READINGS["priority_clock"]))
    lead: str = attrs.field(default="approaching", validator=v.one_of(*READINGS["lead"]))
    map_sync: str = attrs.field(default="all", validator=v.one_of(*READINGS["map_sync"]))
    on_failure: str = attrs.field(default="keep", validator=v.one_of(*READINGS["on_failure"]))

    def __attrs_post_init__(self) -> None:
        if self.min_state_duration > self.max_state_duration:
            raise ConfigError(
                f"min_state_duration ({self.min_state_duration} s) must not exceed "
                f"max_state_duration ({self.max_state_duration} s)"
            )
        clearance = self.yellow_duration + self.all_red_duration
        if clearance >= self.min_state_duration:
            raise ConfigError(
                f"yellow_duration + all_red_duration ({clearance} s) must be shorter than "
                f"min_state_duration ({self.min_state_duration} s): a state includes its clearance"
            )
        if self.map_timeout > self.map_length:
            raise ConfigError(
                f"map_timeout ({self.map_timeout} s) must not exceed map_length "
                f"({self.map_length} s): records are dropped after map_length"
            )

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> V2IParams:
        """Build from a mapping, converting strings (e.g. from ``--param``)."""
        return cls().with_values(values)

    def with_values(self, values: Mapping[str, Any]) -> V2IParams:
        """A copy with some fields replaced; strings are converted to the field's type."""
        return evolve_checked(self, values)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a plain dict (name -> value, in their units)."""
        return attrs.asdict(self)


def coerce(cls: type, name: str, value: Any) -> Any:
    """Check that ``name`` is a field of ``cls``; convert ``value`` (possibly text) to the field's type.

    Raises
    ------
    ConfigError
        Unknown field (with the closest name), or text that is not a value of
        the field's type.
    """
    fields = attrs.fields_dict(cls)
    if name not in fields:
        raise ConfigError(f"unknown parameter {name!r} of {cls.__name__}{did_you_mean(name, fields)}")
    return from_text(cls, name, value)


def evolve_checked(inst: Any, values: Mapping[str, Any]) -> Any:
    """``attrs.evolve`` with names checked and strings converted to field types."""
    cls = type(inst)
    converted = {k: coerce(cls, k, val) for k, val in values.items()}
    return attrs.evolve(inst, **converted)
