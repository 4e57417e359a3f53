"""Parameters of the attacks and of the RSU's defences (docs/security.md).

``--param attack.NAME=VALUE`` sets a field of :class:`AttackParams`,
``--param defence.NAME=VALUE`` one of :class:`DefenceParams`; each is checked
at construction, with a message naming the parameter, the value and the rule.
"""

from __future__ import annotations

import attrs

from .. import validate as v

#: B, what IEEE 1609.2 adds to a message signed with a certificate digest
#: (IEEE Std 1609.2-2016, the ``Ieee1609Dot2Data`` / ``SignedData`` ASN.1 in
#: COER): protocol version 1, content choice 1, ``hashId`` 1, ``tbsData``
#: header (``psid`` 1, ``generationTime`` Time64 8, presence bits 1),
#: ``signer`` choice 1 + ``HashedId8`` digest 8, ``signature`` choice 1 +
#: ECDSA NIST P-256 (``r`` as a compressed curve point 1 + 32, ``s`` 32).
AUTH_DIGEST_BYTES = 1 + 1 + 1 + (1 + 8 + 1) + (1 + 8) + (1 + 33 + 32)


@attrs.frozen(kw_only=True)
class AttackParams:
    """What the attackers of a run are and do (``--param attack.NAME=VALUE``).

    Attributes
    ----------
    share : float
        Share of the equipped vehicles that attack (``falsify``, ``ghost``,
        ``replay``, ``flood``), drawn from the run's seed; at least one
        attacker whenever the run has an equipped vehicle. For ``roadside``:
        the share of the RSUs with a roadside attacker next to them (at least
        one).
    claim : float
        m, the distance to the light that a falsifying vehicle claims at most
        (within ``d_min``), and the spacing of the ghost vehicles' claimed
        queue.
    ghosts : int
        Identities a ``ghost`` or ``roadside`` attacker invents.
    delay : float
        s, age of the messages a ``replay`` attacker sends again.
    rate : float
        messages/s a ``flood`` attacker sends on top of its own reports.
    range : float
        m: a ``ghost`` attacker invents vehicles while it is within this
        distance of its stop line; a ``replay`` attacker records the vehicles
        within this distance of it (a falsifying vehicle lies wherever an RSU
        may hear it).
    offset : float
        m, distance of a ``roadside`` attacker from the light.
    interval : float
        s, how often a ghost / roadside identity reports (and asks for green).
    """

    share: float = attrs.field(default=0.05, validator=v.probability)
    claim: float = attrs.field(default=10.0, validator=v.positive)  # m
    ghosts: int = attrs.field(default=3, validator=v.positive_int)
    delay: float = attrs.field(default=10.0, validator=v.positive)  # s
    rate: float = attrs.field(default=100.0, validator=v.positive)  # messages/s
    range: float = attrs.field(default=100.0, validator=v.positive)  # m
    offset: float = attrs.field(default=30.0, validator=v.positive)  # m
    interval: float = attrs.field(default=0.5, validator=v.positive)  # s


@attrs.frozen(kw_only=True)
class DefenceParams:
    """How the RSU's defences judge what it receives (``--param defence.NAME=VALUE``).

    Attributes
    ----------
    auth_bytes : int
        B, what authentication adds to every frame (default
        :data:`AUTH_DIGEST_BYTES`, IEEE 1609.2 signed data with a certificate
        digest and an ECDSA P-256 signature).
    max_age : float
        s, a signed message older than this (its generation time against the
        RSU's clock) is stale.
    lane_tolerance : float
        m, how far from the centre line of one of the junction's edges a
        reported position may be.
    box : float
        m, radius around the light where any position is on the junction.
    entry_distance : float
        m, a vehicle first heard by an RSU must be at least this far from the
        light (vehicles come from upstream; none appears at the stop line).
    max_speed : float
        m/s, the largest speed a vehicle can report or reach between reports.
    speed_tolerance : float
        m/s, how far the reported speed may be from the speed the trajectory
        shows over ``window``.
    window : float
        s, the span of trajectory the speed check averages over (at least
        two traffic steps: fixes come once a step).
    heading_tolerance : float
        degrees, how far a BSM's heading may be from its lane's direction.
    rate : float
        messages/s a sender may send to an RSU, on average.
    burst : float
        messages a sender may send at once (the token bucket's depth).
    ban : float
        s, how long an RSU ignores a sender over its rate (and closes its
        connection).
    """

    auth_bytes: int = attrs.field(default=AUTH_DIGEST_BYTES, validator=v.positive_int)  # B
    max_age: float = attrs.field(default=2.0, validator=v.positive)  # s
    lane_tolerance: float = attrs.field(default=5.0, validator=v.positive)  # m
    box: float = attrs.field(default=15.0, validator=v.positive)  # m
    entry_distance: float = attrs.field(default=50.0, validator=v.non_negative)  # m
    max_speed: float = attrs.field(default=50.0, validator=v.positive)  # m/s
    speed_tolerance: float = attrs.field(default=5.0, validator=v.positive)  # m/s
    window: float = attrs.field(default=3.0, validator=v.positive)  # s
    heading_tolerance: float = attrs.field(default=45.0, validator=v.positive)  # degrees
    rate: float = attrs.field(default=25.0, validator=v.positive)  # messages/s
    burst: float = attrs.field(default=10.0, validator=v.positive)  # messages
    ban: float = attrs.field(default=10.0, validator=v.non_negative)  # s
