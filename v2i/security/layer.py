"""The security layer of a run: attackers on the air, defences at the RSUs (docs/security.md).

The composer (:class:`v2i.simulation.Simulation`) builds one
:class:`SecurityLayer` when a run has an attack or a defence, and calls it
at four points: it hands the protocol a :class:`Channel` instead of the comm
backend (what the applications send is tampered with by attacking vehicles
and signed where authentication is on); it adds the attackers' invented
identities to the radio's nodes; after the protocol's periodic work, the
attack sends its own frames; and what the comm backend delivers passes
:meth:`SecurityLayer.deliver` before the protocol sees it (deliveries to
invented identities go to the attack, messages to the RSUs through the
defences). Without an attack and a defence nothing of this runs, and a run
is exactly what it is without the layer.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import attrs
import numpy as np

from ..errors import ConfigError
from ..types import VEHICLE_BASE, Delivered, Kind
from .attacks import ATTACKS, Attack, Context
from .defences import DEFENCES, REASONS, Auth, Credentials, Plausibility, RateLimit, Signer
from .params import AttackParams, DefenceParams

_REPORT, _REQUEST, _BSM, _ELECTED = int(Kind.REPORT), int(Kind.REQUEST), int(Kind.BSM), int(Kind.ELECTED)
_JUDGED = (_REPORT, _REQUEST, _BSM)


@attrs.frozen(kw_only=True)
class SecuritySpec:
    """The attack and the defences of a run, checked (what :func:`v2i.resolve.resolve` builds).

    Attributes
    ----------
    attack : str or None
        Registry name (:data:`v2i.security.ATTACKS`), None for none.
    defences : tuple of str
        Registry names (:data:`v2i.security.DEFENCES`), in the order of the checks.
    attack_params : AttackParams
    defence_params : DefenceParams
    """

    attack: str | None = None
    defences: tuple[str, ...] = ()
    attack_params: AttackParams = attrs.field(factory=AttackParams)
    defence_params: DefenceParams = attrs.field(factory=DefenceParams)

    @property
    def active(self) -> bool:
        """Whether the run has an attack or a defence."""
        return self.attack is not None or bool(self.defences)


def parse_defences(value: Any) -> tuple[str, ...]:
    """``"auth,ratelimit"``, a list of names or None -> checked names in the order of the checks.

    Raises
    ------
    ConfigError
        An unknown name (with the valid ones and the closest), or a value that
        is neither text nor a list of names.
    """
    if value is None or value == "" or value == ():
        return ()
    if isinstance(value, str):
        names = [s.strip() for s in value.split(",") if s.strip()]
    elif isinstance(value, (list, tuple)) and all(isinstance(s, str) for s in value):
        names = [s.strip() for s in value]
    else:
        raise ConfigError(
            f"defence must be a comma-separated list of defence names ({', '.join(DEFENCES)}), got {value!r}"
        )
    for n in names:
        DEFENCES.get(n)
    order = list(DEFENCES)
    return tuple(sorted(dict.fromkeys(names), key=order.index))


def check_attack(value: Any) -> str | None:
    """An attack name, checked against the registry (None: no attack)."""
    if value is None or value == "" or value == "none":
        return None
    if not isinstance(value, str):
        raise ConfigError(f"attack must be an attack name ({', '.join(ATTACKS)}) or None, got {value!r}")
    ATTACKS.get(value)
    return value


class Channel:
    """The comm backend as the protocol's applications see it under attack or authentication.

    ``send`` and ``broadcast`` go through the attack's tampering and the
    signer; every other attribute is the comm backend's own.
    """

    def __init__(self, comm: Any, layer: SecurityLayer) -> None:
        self._comm = comm
        self._layer = layer

    def __getattr__(self, name: str) -> Any:
        return getattr(self._comm, name)

    def send(self, msgs: np.ndarray, t: float) -> None:
        """Send ``msgs`` at ``t`` through the tampering and the signer."""
        self._comm.send(self._layer.outgoing(msgs, t), t)

    def broadcast(self, msgs: np.ndarray, t: float) -> None:
        """Broadcast ``msgs`` at ``t`` through the tampering and the signer."""
        self._comm.broadcast(self._layer.outgoing(msgs, t), t)


class SecurityLayer:
    """The attack (if any) and the RSUs' defences of one run.

    Parameters
    ----------
    spec : SecuritySpec
    """

    def __init__(self, spec: SecuritySpec) -> None:
        self.spec = spec
        self.rejected: Counter[str] = Counter()

    def attach(self, *, network, rsus, trips, params, protocol, tick: float, rng: np.random.Generator) -> None:
        """Start fresh for a run: credentials, the attackers (drawn from ``rng``), the defences' tables."""
        n_trips = len(trips.depart)
        n_j = len(network.junctions)
        self.n_trips = n_trips
        self.persona_base = VEHICLE_BASE + n_trips
        self.protocol = protocol
        self.params = params
        self.rejected = Counter()
        # Keys first, then the attackers: the attack's draws do not depend on whether auth is on.
        creds = Credentials(n_trips, n_j, rng)
        dp = self.spec.defence_params
        names = self.spec.defences
        self.signer = Signer(creds, dp.auth_bytes) if "auth" in names else None
        self.checks: list[Any] = []
        for n in names:
            cls = DEFENCES.get(n)
            if cls is Auth:
                self.checks.append(Auth(dp, creds, n_j))
            elif cls is Plausibility:
                self.checks.append(Plausibility(dp, network))
            elif cls is RateLimit:
                self.checks.append(RateLimit(dp, n_j))
            else:  # a defence of the user's own: (params, network) -> judge
                self.checks.append(cls(dp, network))
        self.plausibility = next((c for c in self.checks if isinstance(c, Plausibility)), None)
        self.ratelimit = next((c for c in self.checks if isinstance(c, RateLimit)), None)
        self.attack: Attack | None = None
        if self.spec.attack is not None:
            name = getattr(protocol, "name", type(protocol).__name__)
            interval = getattr(protocol, "interval", None) or params.position_send_interval
            self.attack = ATTACKS.get(self.spec.attack)(self.spec.attack_params)
            self.attack.attach(
                Context(
                    network=network,
                    rsus=np.asarray(rsus, np.int64),
                    n_trips=n_trips,
                    equipped=np.asarray(trips.equipped, bool),
                    protocol=name,
                    tick=float(tick),
                    report_interval=float(interval),
                    rng=rng,
                    persona_base=self.persona_base,
                )
            )

    def channel(self, comm: Any) -> Channel:
        """What the protocol sends through."""
        return Channel(comm, self)

    def payload_size(self) -> int:
        """B, the payload of one application message of the run's protocol (before signing)."""
        return int(getattr(self.protocol, "size_bytes", self.params.payload_bytes))

    # -- sending -----------------------------------------------------------------------
    def outgoing(self, msgs: np.ndarray, t: float) -> np.ndarray:
        """An application's batch as it goes on the air: tampered with, then signed."""
        if msgs.size == 0:
            return msgs
        if self.attack is not None:
            msgs = self.attack.tamper(msgs, t)
        if self.signer is not None:
            msgs = self.signer.sign(msgs)
            if self.plausibility is not None:
                self._note_elected(msgs)
        elif self.plausibility is not None:
            self._note_elected(msgs)
        if self.attack is not None:
            self.attack.overhear(msgs, t)
        return msgs

    def _note_elected(self, msgs: np.ndarray) -> None:
        el = msgs["kind"] == _ELECTED
        if el.any():
            self.plausibility.saw_elected(msgs["src"][el], msgs["dst"][el], msgs["sent"][el])

    def emit(self, msgs: np.ndarray, comm: Any, t: float, *, broadcast: bool, sign: Any = None) -> None:
        """Put an attacker's frames on the air.

        ``sign``: None sends them as they are (unsigned, or with a recorded
        signature); ``"self"`` signs each by its sender; an array signs each
        as that node (which may hold no certificate). Nothing is signed in a
        run without authentication.
        """
        if msgs.size == 0:
            return
        if self.signer is not None and sign is not None:
            msgs = self.signer.sign(msgs, signer=None if isinstance(sign, str) else sign)
        (comm.broadcast if broadcast else comm.send)(msgs, t)

    # -- the composer's hooks -------------------------------------------------------------
    def observe(self, vehicles, t: float) -> None:
        """True vehicle states (the attackers know their own)."""
        if self.attack is not None:
            self.attack.observe(
                vehicles.id.astype(np.int64), vehicles.x, vehicles.y, vehicles.edge.astype(np.int64), vehicles.pos
            )

    def nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """(node ids, positions) the radio must place on top of the equipped vehicles."""
        if self.attack is None:
            return np.zeros(0, np.int64), np.zeros((0, 2))
        return self.attack.nodes()

    def tick(self, comm: Any, t: float) -> None:
        """The attack's own frames of this tick."""
        if self.attack is not None:
            self.attack.tick(self, comm, t)

    def deliver(self, d: Delivered, comm: Any, t: float) -> Delivered:
        """What the protocol gets of a delivery: no message to an invented identity, no rejected message."""
        msgs, ev = d.messages, d.events
        base = self.persona_base
        if self.attack is not None:
            pm = msgs["dst"] >= base
            pe = (ev["src"] >= base) | (ev["dst"] >= base)
            if pm.any() or pe.any():
                self.attack.take(msgs[pm], ev[pe], self, comm, t)
                # The RSUs see their connections' events (they learn and forget the connections by them).
                msgs = msgs[~pm]
        if self.checks and msgs.size:
            judged = (msgs["dst"] >= 0) & (msgs["dst"] < VEHICLE_BASE) & np.isin(msgs["kind"], _JUDGED)
            sel = np.flatnonzero(judged)
            if sel.size:
                why = np.full(sel.size, "", object)
                for check in self.checks:
                    ok = np.flatnonzero(why == "")
                    if ok.size == 0:
                        break
                    why[ok] = check.judge(msgs[sel[ok]], t)
                bad = why != ""
                if bad.any():
                    self.rejected.update(why[bad].tolist())
                    keep = np.ones(msgs.size, bool)
                    keep[sel[bad]] = False
                    msgs = msgs[keep]
            if self.ratelimit is not None:
                conns = self.ratelimit.to_close()
                if conns.size:
                    comm.close(conns, t)
        return Delivered(msgs, ev)

    def stats(self) -> dict[str, Any]:
        """Counters of the attack (JSON-able)."""
        return self.attack.stats() if self.attack is not None else {}

    def rejected_counts(self) -> dict[str, int]:
        """Messages the RSUs rejected, by reason (every reason of the defences on, zeros included)."""
        out = {r: 0 for n in self.spec.defences for r in REASONS.get(n, ())}
        out.update({k: int(v) for k, v in self.rejected.items()})
        return out
