"""Validation experiments of the radio models against analytic references.

This module sits above the layers: :func:`compare` runs whole simulations, so
it may not live in :mod:`v2i.comm` (which never imports the composer). Each
function runs a small, self-contained experiment through the public
:class:`~v2i.comm.base.CommBackend` calls and returns a plain dict (what
``v2i validate-comm ... --json`` prints).
"""

from __future__ import annotations

import math
import time

import attrs
import numpy as np

from . import validate as v
from .comm import mac, phy
from .comm.event import EventLevel80211p
from .comm.propagation import Propagation, PropagationParams
from .comm.statistical import Statistical80211p
from .errors import ConfigError, UnknownBackend
from .params import V2IParams
from .registry import Registry
from .types import VEHICLE_BASE, Kind, messages

#: Radio models the validation experiments compare against their references.
MODELS: Registry = Registry("validation model", axis="validation", error=UnknownBackend)
MODELS.register("statistical", Statistical80211p)
MODELS.register("event", EventLevel80211p)


def saturation(
    stations: int, payload_bytes: int, *, duration: float = 10.0, rate_mbps: float = 27.0, seed: int = 0
) -> dict:
    """``stations`` saturated senders around one sink, unicast UDP with MAC ACKs, AC_BE.

    The stations sit on a 10 m circle around the sink (all in range of each
    other, equal received powers, no fading: only collisions lose frames, as
    in Bianchi's model); each keeps its queue full. The measured collision
    probability is the share of data attempts left without a MAC ACK.
    """
    if isinstance(stations, bool) or not isinstance(stations, (int, np.integer)) or not 1 <= stations <= 500:
        raise ConfigError(f"stations must be an integer within [1, 500], got {stations!r}")
    if (
        isinstance(payload_bytes, bool)
        or not isinstance(payload_bytes, (int, np.integer))
        or not (1 <= payload_bytes <= phy.MAX_PAYLOAD_B["udp"])
    ):
        raise ConfigError(
            f"payload_bytes must be an integer within [1, {phy.MAX_PAYLOAD_B['udp']}] (MTU), got {payload_bytes!r}"
        )
    v.check("duration", duration, v.positive)
    rate = phy.check_rate(float(rate_mbps) * 1e6, "rate")
    params = V2IParams(data_rate_bps=rate, payload_bytes=min(int(payload_bytes), phy.MAX_PAYLOAD_B["tcp"]))
    # The queue is refilled every refill_s; 64 frames outlast it at any load, so it never runs dry.
    mac_p = phy.MacParams(access_category="AC_BE", queue_limit=64)
    model = EventLevel80211p(propagation=PropagationParams(fading="none"), mac=mac_p)
    model.attach(np.array([0]), np.array([[0.0, 0.0]]), params, np.random.default_rng(seed))
    ang = 2 * math.pi * np.arange(stations) / stations
    ids = VEHICLE_BASE + np.arange(stations, dtype=np.int64)
    model.update_positions(ids, np.column_stack([10 * np.cos(ang), 10 * np.sin(ang)]), 0.0)
    warmup = min(1.0, duration / 10)
    refill_s = 0.005
    t = 0.0
    delivered_bits = 0
    frames0 = retries0 = fails0 = acks0 = None
    w0 = time.perf_counter()
    while t < warmup + duration - 1e-12:
        for node in ids.tolist():
            e = model.edcafs.get(model.slot_of[node])
            have = len(e.queue) if e is not None else 0
            need = mac_p.queue_limit - have
            if need > 0:
                model.unicast(messages(need, kind=Kind.DATA, src=node, dst=0, size=payload_bytes, sent=t), t)
        t = round(t + refill_s, 9)
        d = model.advance(t)
        if t > warmup + 1e-12:
            delivered_bits += 8 * int(d.messages["size"].sum())
        if frames0 is None and t >= warmup - 1e-12:
            ex = model.stats().extra
            retries0, fails0, acks0 = ex["mac_retries"], ex["mac_failures"], ex["acks"]
            frames0 = True
    ex = model.stats().extra
    retries, fails, acks = ex["mac_retries"] - retries0, ex["mac_failures"] - fails0, ex["acks"] - acks0
    attempts = acks + retries + fails
    ref = mac.bianchi_saturation(int(stations), int(payload_bytes), rate_bps=rate, ac="AC_BE")
    thr = delivered_bits / duration
    p = (retries + fails) / attempts if attempts else 0.0
    return {
        "stations": int(stations),
        "payload_bytes": int(payload_bytes),
        "duration": float(duration),
        "rate_mbps": rate / 1e6,
        "throughput_bps": thr,
        "collision_probability": p,
        "bianchi_throughput_bps": ref["throughput_bps"],
        "bianchi_collision_probability": ref["collision_probability"],
        "throughput_error": thr / ref["throughput_bps"] - 1.0,
        "collision_probability_error": (p / ref["collision_probability"] - 1.0)
        if ref["collision_probability"]
        else None,
        "attempts": int(attempts),
        "events": int(ex["events"]),
        "wall_time_s": time.perf_counter() - w0,
    }


def pdr(
    model: str,
    distance: float,
    *,
    frames: int = 2000,
    interval: float = 0.01,
    seed: int = 0,
    propagation: PropagationParams | None = None,
) -> dict:
    """Delivery ratio of broadcasts from an RSU to a vehicle ``distance`` m away, no other traffic."""
    v.check("distance", distance, v.non_negative)
    v.check("frames", frames, v.positive_int)
    v.check("interval", interval, v.positive)
    params = V2IParams()
    prop = propagation if propagation is not None else PropagationParams()
    comm = MODELS.get(model)(propagation=prop)
    comm.attach(np.array([0]), np.array([[0.0, 0.0]]), params, np.random.default_rng(seed))
    veh = np.array([VEHICLE_BASE], np.int64)
    xy = np.array([[float(distance), 0.0]])
    received = 0
    for k in range(frames):
        t = k * interval
        comm.update_positions(veh, xy, t)
        comm.broadcast(messages(1, kind=Kind.BEACON, src=0, size=params.payload_bytes, sent=t), t)
        received += int(comm.advance(t + interval).messages.size)
    analytic = float(
        Propagation(prop, params.frequency_hz).delivery_probability(
            params.tx_power_dbm, np.array([float(distance)]), params.sensitivity_dbm, tx_is_rsu=True
        )[0]
    )
    return {
        "model": model,
        "distance": float(distance),
        "frames": int(frames),
        "pdr": received / frames,
        "analytic_pdr": analytic,
    }


def pdr_curve(distances, *, frames: int = 2000, seed: int = 0) -> list[dict]:
    """Both models' PDR at each distance, with the analytic link-budget value."""
    out = []
    for d in distances:
        s = pdr("statistical", d, frames=frames, seed=seed)
        e = pdr("event", d, frames=frames, seed=seed)
        out.append({"distance": float(d), "statistical": s["pdr"], "event": e["pdr"], "analytic": s["analytic_pdr"]})
    return out


COMPARE_KEYS = (
    "ended",
    "running",
    "mean_travel_time",
    "mean_travel_time_equipped",
    "mean_action_interval",
    "tcp_delay_mean",
    "rsu_throughput_bps",
    "app_data_rate_bps",
    "messages_sent",
    "messages_delivered",
    "wall_time_s",
)


def compare(cfg, models=("ideal", "statistical", "event")) -> dict:
    """The same run (a :class:`~v2i.config.RunConfig`) on each comm model, side by side.

    Raises
    ------
    ConfigError
        ``models`` names no model.
    """
    from .errors import ConfigError
    from .resolve import run_config

    if isinstance(models, str) or not models:
        raise ConfigError(f"models must name at least one comm model (e.g. ideal,statistical,event), got {models!r}")
    rows = {}
    for name in models:
        res = run_config(attrs.evolve(cfg, comm=name))
        d = res.to_dict()
        rows[name] = {k: d.get(k) for k in COMPARE_KEYS}
        rows[name]["comm_extra"] = d.get("comm_extra")
    return {"scenario": cfg.scenario, "seed": cfg.seed, "penetration": cfg.penetration, "models": rows}
