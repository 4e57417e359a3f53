"""SUMO's depart attributes (``departSpeed``, ``departPos``, ``departLane``) in the cellular automaton.

The attributes are those of SUMO's vehicles, trips and flows
(https://sumo.dlr.de/docs/Definition_of_Vehicles,_Vehicle_Types,_and_Routes.html,
section "A Vehicle's depart and arrival parameter"). Where a vehicle gives
none, the configuration's ``--default.departspeed`` and
``--default.departlane`` apply, else SUMO's own defaults, which depend on its
version: ``departSpeed="avg"`` and ``departLane="best_prob"`` from SUMO
1.27.0 on ("The default values for options --default.departspeed was changed
from 0 to avg ... --default.departlane ... from first to best_prob", SUMO's
ChangeLog, 1.27.0, #16888), ``0`` and ``first`` before; ``departPos`` has
no such option (``base``). SUMO's ``<vType>`` takes none of them (its schema,
``data/xsd/types/route.xsd`` of the wheel, lists them only for vehicles,
trips and flows). How each value is honoured on the automaton's cells:

``departSpeed``, converted to whole cells per tick and
capped at the lane's ``v_max``:

* a number (m/s), ``desired``, ``speedLimit``: that speed (the automaton's
  drivers all aim at the speed limit, so the last two are ``v_max``); if it
  is not safe (more than the free cells ahead of the vehicle's front), the
  insertion waits, as SUMO delays it;
* ``max``, ``random`` (uniform in ``[0, v_max]``), ``avg`` (mean speed of
  the vehicles on the lane, ``v_max`` on an empty lane), ``last`` (speed of
  the lane's most upstream vehicle, ``v_max`` on an empty lane): adapted
  down to the free cells ahead, as SUMO adapts them.

``departPos`` (SUMO's default ``base``; the front's position on the lane):

* ``base``: rear at the lane's start, as without attributes;
* a number (m; a negative one counts from the lane's end): the front in
  the cell holding it, moved so that the whole vehicle is on the lane;
* ``last``: as close behind the lane's most upstream vehicle as the speed
  is safe (its rear minus the speed in cells), at the lane's end when the
  lane is empty; the speed is kept and the position adapted;
* ``random``: a uniform cell on the lane (the whole vehicle on it);
* ``free``: at the lane's start if the vehicle fits there, else in the
  first free stretch from downstream that holds it, as far downstream as
  its speed (lowered to fit) is safe (SUMO's ``MSLane::freeInsertion``);
* ``random_free``: ``random``, or ``free`` where the random cell is taken
  (SUMO tries ten random positions first).

``departLane``:

* a number: that lane (the edge's last lane if it has fewer);
* ``free``, ``allowed``: the lane with the fewest vehicles (every lane of
  the picture allows the automaton's vehicles), the lowest index on a tie;
* ``random``: a uniform lane of the edge;
* ``best``, ``best_prob``, ``first``: a lane serving the vehicle's first
  turn, the one with the most room at its start (the automaton has no
  strategic lane changes to reach it from the rightmost lane, as SUMO's
  ``first`` vehicles do).

Random values are drawn at load, one row of three uniforms per vehicle,
from the automaton's stream, and only when some vehicle asks for a random
value: runs without such attributes draw nothing more.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import attrs
import numpy as np

from ..errors import ConfigError

#: departSpeed kinds. "Adapted" kinds are lowered to the room ahead; the others wait for it.
SPEED_ZERO, SPEED_GIVEN, SPEED_MAX, SPEED_DESIRED, SPEED_LIMIT, SPEED_RANDOM, SPEED_AVG, SPEED_LAST = range(8)
_SPEED = {"max": SPEED_MAX, "desired": SPEED_DESIRED, "speedLimit": SPEED_LIMIT, "random": SPEED_RANDOM}
_SPEED |= {"avg": SPEED_AVG, "last": SPEED_LAST}
ADAPTED = frozenset({SPEED_MAX, SPEED_RANDOM, SPEED_AVG, SPEED_LAST})
#: departPos kinds.
POS_BASE, POS_GIVEN, POS_LAST, POS_RANDOM, POS_FREE, POS_RANDOM_FREE = range(6)
_POS = {"base": POS_BASE, "last": POS_LAST, "random": POS_RANDOM, "free": POS_FREE, "random_free": POS_RANDOM_FREE}
#: departLane kinds.
LANE_BEST, LANE_GIVEN, LANE_FREE, LANE_RANDOM = range(4)
_LANE = {"best": LANE_BEST, "first": LANE_BEST, "free": LANE_FREE, "allowed": LANE_FREE, "random": LANE_RANDOM}


@attrs.frozen
class DepartRules:
    """Per trip: the kind and value of each depart attribute (see the module docstring).

    Attributes
    ----------
    special : ndarray of bool
        Trips with any attribute other than SUMO's defaults (the others are
        inserted as without attributes).
    speed_kind, pos_kind, lane_kind : ndarray of int8
    speed_value : ndarray of float
        m/s, for ``SPEED_GIVEN``.
    pos_value : ndarray of float
        m, for ``POS_GIVEN`` (negative: from the lane's end).
    lane_value : ndarray of int
        Lane index, for ``LANE_GIVEN``.
    needs_draws : bool
        Whether some trip asks for a random value.
    """

    special: np.ndarray
    speed_kind: np.ndarray
    speed_value: np.ndarray
    pos_kind: np.ndarray
    pos_value: np.ndarray
    lane_kind: np.ndarray
    lane_value: np.ndarray
    needs_draws: bool


def _number(value: str, name: str, attr: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise ConfigError(f"vehicle {name!r}: {attr}={value!r} is not a number nor one of SUMO's values") from None
    if not math.isfinite(x):
        raise ConfigError(f"vehicle {name!r}: {attr}={value!r} must be finite")
    return x


def sumo_defaults(version: str) -> dict[str, str]:
    """SUMO's own ``departSpeed``/``departLane`` defaults for vehicles that give none, by SUMO ``version``."""
    try:
        major, minor = (int(x) for x in version.split(".")[:2])
    except ValueError:
        major, minor = 1, 27  # an unknown version: the defaults of the wheels v2i is tested with
    if (major, minor) >= (1, 27):
        return {"departSpeed": "avg", "departLane": "best_prob"}
    return {"departSpeed": "0", "departLane": "first"}


def config_defaults(options: Sequence[str], version: str | None = None) -> dict[str, str]:
    """Defaults for vehicles without depart attributes: SUMO's own (``version``), then the configuration's.

    ``options`` are the configuration's further SUMO options (``--default.departspeed``,
    ``--default.departlane``); ``version`` None: no SUMO defaults, the configuration's only.
    """
    out = sumo_defaults(version) if version is not None else {}
    for flag, attr in (("--default.departspeed", "departSpeed"), ("--default.departlane", "departLane")):
        if flag in options:
            k = list(options).index(flag)
            if k + 1 < len(options):
                out[attr] = options[k + 1]
    return out


def depart_rules(specs: Sequence | None, defaults: dict[str, str] | None = None) -> DepartRules | None:
    """The depart rules of the trips' specs, or None when every trip has SUMO's defaults.

    Raises
    ------
    ConfigError
        A value SUMO does not know, naming the vehicle and the attribute.
    """
    if specs is None:
        return None
    defaults = defaults or {}
    n = len(specs)
    sk = np.zeros(n, np.int8)
    sv = np.zeros(n)
    pk = np.zeros(n, np.int8)
    pv = np.zeros(n)
    lk = np.zeros(n, np.int8)
    lv = np.zeros(n, np.int64)
    for k, sp in enumerate(specs):
        got = dict(defaults)
        if sp is not None:
            got.update((a, val) for a, val in sp.attrs if a in ("departSpeed", "departPos", "departLane"))
        name = getattr(sp, "name", str(k))
        s = got.get("departSpeed")
        if s is not None:
            if s in _SPEED:
                sk[k] = _SPEED[s]
            else:
                x = _number(s, name, "departSpeed")
                if x < 0:
                    raise ConfigError(f"vehicle {name!r}: departSpeed={s!r} must be >= 0")
                if x > 0:
                    sk[k], sv[k] = SPEED_GIVEN, x
        p = got.get("departPos")
        if p is not None:
            if p in _POS:
                pk[k] = _POS[p]
            elif p in ("stop", "splitFront", "random_location"):
                raise ConfigError(f"vehicle {name!r}: departPos={p!r} is not supported by the automaton")
            else:
                pk[k], pv[k] = POS_GIVEN, _number(p, name, "departPos")
        ln = got.get("departLane")
        if ln is not None:
            if ln in _LANE:
                lk[k] = _LANE[ln]
            elif ln == "best_prob":
                lk[k] = LANE_BEST
            else:
                x = _number(ln, name, "departLane")
                if x < 0 or x != int(x):
                    raise ConfigError(f"vehicle {name!r}: departLane={ln!r} must be a lane index >= 0")
                lk[k], lv[k] = LANE_GIVEN, int(x)
    special = (sk != SPEED_ZERO) | (pk != POS_BASE) | (lk != LANE_BEST)
    if not special.any():
        return None
    draws = bool(
        np.isin(sk, [SPEED_RANDOM]).any()
        or np.isin(pk, [POS_RANDOM, POS_RANDOM_FREE]).any()
        or (lk == LANE_RANDOM).any()
    )
    return DepartRules(special, sk, sv, pk, pv, lk, lv, draws)


class LaneOccupancy:
    """The vehicles on every lane this tick, for placing a vehicle anywhere on a lane.

    Parameters
    ----------
    keys : ndarray of int
        Global front cells (lane offset + cell) of the vehicles in the network.
    speeds : ndarray of int
        Their speeds (cells/tick), same order.
    lane_off, lane_len : ndarray of int
        Per lane, its first global cell and its number of cells.
    protected : ndarray of int
        Per lane, cells at its start still under a vehicle that left it.
    veh : int
        Cells a vehicle takes.
    """

    def __init__(self, keys, speeds, lane_off, lane_len, protected, veh: int) -> None:
        order = np.argsort(keys, kind="stable")
        self.keys = np.asarray(keys, np.int64)[order]
        self.speeds = np.asarray(speeds, np.int64)[order]
        self.lane_off = np.asarray(lane_off, np.int64)
        self.lane_len = np.asarray(lane_len, np.int64)
        self.prot = np.asarray(protected, np.int64)
        self.veh = int(veh)

    def add(self, key: int, speed: int) -> None:
        """A vehicle placed this tick."""
        k = int(np.searchsorted(self.keys, key))
        self.keys = np.insert(self.keys, k, key)
        self.speeds = np.insert(self.speeds, k, speed)

    def lane(self, lane: int) -> tuple[np.ndarray, np.ndarray]:
        """Fronts (cells from the lane's start, upstream first) and speeds of the vehicles on ``lane``."""
        o = int(self.lane_off[lane])
        a, b = np.searchsorted(self.keys, [o, o + int(self.lane_len[lane])])
        return self.keys[a:b] - o, self.speeds[a:b]

    def count(self, lane: int) -> int:
        """Vehicles on ``lane``."""
        return int(self.lane(lane)[0].size)

    def place(self, lane: int, pos_kind: int, pos_m: float, cell: float, speed: int, adapted: bool, u: float):
        """``(front cell, speed)`` of a vehicle inserted on ``lane``, or None if it must wait.

        ``speed`` is the wanted speed (cells/tick), lowered to the room ahead
        when ``adapted``; ``u`` is the vehicle's uniform draw for a random position.
        """
        L, Lc = self.veh, int(self.lane_len[lane])
        if Lc < L:
            return None
        fronts, _ = self.lane(lane)
        prot = int(self.prot[lane])
        # occupied stretches [rear, front] on the lane, upstream first
        rears = np.maximum(fronts - (L - 1), 0)
        if prot > 0:
            rears, fronts = np.r_[0, rears], np.r_[prot - 1, fronts]
        lo, hi = L - 1, Lc - 1  # the front's cells with the whole vehicle on the lane
        if pos_kind == POS_BASE:
            p = lo
        elif pos_kind == POS_GIVEN:
            x = pos_m if pos_m >= 0 else Lc * cell + pos_m
            p = min(max(int(round(x / cell)) - 1, lo), hi)
        elif pos_kind == POS_LAST:
            if fronts.size == 0:
                return hi, speed
            p = int(rears[0]) - 1 - speed  # the speed is kept, the position adapted
            return (p, speed) if p >= lo else None
        elif pos_kind in (POS_RANDOM, POS_RANDOM_FREE):
            p = lo + min(int(u * (hi - lo + 1)), hi - lo)
            if pos_kind == POS_RANDOM_FREE and not self._fits(p, rears, fronts):
                return self._free(rears, fronts, lo, hi, speed, adapted)
        else:
            return self._free(rears, fronts, lo, hi, speed, adapted)
        if not self._fits(p, rears, fronts):
            return None
        return self._speed_at(p, rears, fronts, speed, adapted)

    def _fits(self, p: int, rears: np.ndarray, fronts: np.ndarray) -> bool:
        r = p - (self.veh - 1)
        return not bool(((fronts >= r) & (rears <= p)).any())

    @staticmethod
    def _speed_at(p: int, rears: np.ndarray, fronts: np.ndarray, speed: int, adapted: bool):
        ahead = np.flatnonzero(rears > p)
        gap = int(rears[ahead[0]]) - p - 1 if ahead.size else None
        if gap is None or speed <= gap:
            return p, speed
        return (p, gap) if adapted else None

    def _free(self, rears, fronts, lo, hi, speed, adapted):
        """SUMO's ``free`` (``MSLane::freeInsertion``): at the lane's start, else in the free stretches.

        The stretches are tried from downstream (after the lane's most
        downstream vehicle, up to the lane's end) to upstream, the front as far
        downstream as the speed, lowered to fit the stretch, is safe.
        """
        if self._fits(lo, rears, fronts):
            return self._speed_at(lo, rears, fronts, speed, True)
        starts = np.r_[0, fronts + 1]  # first free cell of each stretch
        ends = np.r_[rears - 1, hi]  # its last free cell (the lane's end for the most downstream)
        for k in range(starts.size - 1, -1, -1):
            room = int(ends[k]) - (int(starts[k]) + self.veh - 1)  # front cells the stretch offers, minus one
            if room < 0:
                continue
            s = speed if k == starts.size - 1 else min(speed, room)
            p = int(ends[k]) - (0 if k == starts.size - 1 else s)
            p = max(min(p, hi), lo)
            if self._fits(p, rears, fronts):
                return p, s
        return None


__all__ = ["DepartRules", "LaneOccupancy", "config_defaults", "depart_rules"]
