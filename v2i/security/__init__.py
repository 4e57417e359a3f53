"""Attacks on the election and the RSU's defences against them (docs/security.md).

``ATTACKS`` and ``DEFENCES`` are registries (``--attack NAME``,
``--defence auth,plausibility,ratelimit``); their parameters are
:class:`AttackParams` (``--param attack.NAME=VALUE``) and
:class:`DefenceParams` (``--param defence.NAME=VALUE``).

=============  ====================================================================
attack         what the attacker sends
=============  ====================================================================
``falsify``    its own reports, with a position within ``claim`` m of the light
``ghost``      reports of invented vehicles queued on its approach
``replay``     recorded reports of other vehicles, ``delay`` s later
``flood``      ``rate`` copies per second of its own report
``roadside``   (a unit by the road) unsigned invented vehicles, and requests
=============  ====================================================================

=================  ================================================================
defence            what the RSU rejects
=================  ================================================================
``auth``           unsigned, unknown signer, bad signature, stale, replayed,
                   signer mismatch (IEEE 1609.2-style; simulated signatures)
``plausibility``   off the lanes, wrong heading, appearing near the light, too
                   fast, speed inconsistent with the trajectory, unsolicited
                   requests
``ratelimit``      a sender over ``rate`` messages/s (a token bucket)
=================  ================================================================
"""

from __future__ import annotations

from .attacks import ATTACKS, Attack, Context
from .defences import DEFENCES, REASONS, Auth, Credentials, Plausibility, RateLimit, Signer, token
from .layer import Channel, SecurityLayer, SecuritySpec, check_attack, parse_defences
from .params import AUTH_DIGEST_BYTES, AttackParams, DefenceParams

__all__ = [
    "ATTACKS",
    "AUTH_DIGEST_BYTES",
    "DEFENCES",
    "REASONS",
    "Attack",
    "AttackParams",
    "Auth",
    "Channel",
    "Context",
    "Credentials",
    "DefenceParams",
    "Plausibility",
    "RateLimit",
    "SecurityLayer",
    "SecuritySpec",
    "Signer",
    "check_attack",
    "parse_defences",
    "token",
]
