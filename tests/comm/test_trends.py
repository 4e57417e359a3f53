"""The paper's figure trends on the single junction, on every radio model (ideal, statistical, event).

One test per trend and model, on the corners of a coarse demand x
penetration plane, 300 s, two seeds (means over the seeds where one seed is
noise):

* application data sent per vehicle grows as the mean speed falls (longer
  travel time, more time connected);
* mean TCP delay grows with the communicating vehicles (the ideal channel has
  no delay at any load: there the trend is absent by construction, and the
  test says so);
* RSU throughput is linear in the communicating vehicles: proportional to
  the penetration at a fixed demand, and the delivered share of what the
  vehicles send stays flat from about 10 to about 200 connections;
* the action interval is long at high demand and high penetration (the
  light follows the program: every lead is heard, the priority lead is
  elected) and short at low demand and high penetration.
"""

import functools

import numpy as np
import pytest

from v2i.config import RunConfig
from v2i.resolve import run_config

MODELS = ("ideal", "statistical", "event")
SEEDS = (1, 2)


@functools.cache
def _run(comm: str, demand: float, pen: float, seed: int) -> dict:
    cfg = RunConfig(comm=comm, demand=demand, penetration=pen, duration=300.0, seed=seed)
    return run_config(cfg).to_dict()


def _mean(comm, demand, pen, key):
    return float(np.mean([_run(comm, demand, pen, s)[key] for s in SEEDS]))


@pytest.mark.parametrize("comm", MODELS)
def test_app_data_per_vehicle_grows_as_speed_falls(comm):
    def per_vehicle(d, pen):
        return np.mean(
            [_run(comm, d, pen, s)["app_data_rate_bps"] / _run(comm, d, pen, s)["connections_opened"] for s in SEEDS]
        )

    demands = (200.0, 800.0, 1200.0)
    travel = [_mean(comm, d, 1.0, "mean_travel_time_equipped") for d in demands]
    rate = [per_vehicle(d, 1.0) for d in demands]
    assert travel == sorted(travel), (comm, travel)  # slower as the demand grows
    # Per connection, not per vehicle: at 1200 veh/h lossy links break connections and vehicles
    # reconnect, so 800 and 1200 veh/h are each compared with the free-flowing 200 veh/h only.
    assert min(rate[1:]) > 1.25 * rate[0], (comm, rate)
    # With 30 % equipped (10 to 70 connections) only the ends of the range are above the noise.
    assert per_vehicle(1200.0, 0.3) > per_vehicle(200.0, 0.3), comm


@pytest.mark.parametrize("comm", MODELS)
def test_tcp_delay_grows_with_communicating_vehicles(comm):
    lo, hi = _mean(comm, 200.0, 0.3, "tcp_delay_mean"), _mean(comm, 1200.0, 1.0, "tcp_delay_mean")
    conn_lo = max(_run(comm, 200.0, 0.3, s)["connections_opened"] for s in SEEDS)
    conn_hi = min(_run(comm, 1200.0, 1.0, s)["connections_opened"] for s in SEEDS)
    assert conn_hi > 10 * conn_lo
    if comm == "ideal":
        # The ideal channel delivers every frame at once: no queue, no delay, whatever the load.
        assert lo == hi == 0.0
    else:
        # The mean is dominated by segments retransmitted after an RTO (>= 1 s): vehicles queued at
        # the edge of range keep reporting over a lossy link, and there are more of them as the queues grow.
        assert hi > 5 * lo, (comm, lo, hi)


@pytest.mark.parametrize("comm", MODELS)
def test_rsu_throughput_is_linear_in_communicating_vehicles(comm):
    # At a fixed demand the communicating vehicles are proportional to the penetration:
    # a line through the origin fits the throughput.
    pens = np.array([0.3, 0.6, 1.0])
    thr = np.array([_run(comm, 800.0, p, 1)["rsu_throughput_bps"] for p in pens])
    slope = float(pens @ thr / (pens @ pens))
    r2 = 1 - float(((thr - slope * pens) ** 2).sum() / ((thr - thr.mean()) ** 2).sum())
    assert r2 > 0.98, (comm, thr.tolist(), r2)
    # And the channel delivers the same share of what is sent from ~10 to ~200 connections:
    # no saturation bends the line.
    share = [
        _mean(comm, d, p, "rsu_throughput_bps") / _mean(comm, d, p, "app_data_rate_bps")
        for d, p in ((200.0, 0.3), (800.0, 1.0), (1200.0, 1.0))
    ]
    assert min(share) > 0.95 and max(share) <= 1.0, (comm, share)


@pytest.mark.parametrize("comm", MODELS)
def test_action_interval_long_at_high_demand_short_at_low_demand(comm):
    high = _mean(comm, 1200.0, 1.0, "mean_action_interval")
    low = _mean(comm, 200.0, 1.0, "mean_action_interval")
    assert high > 30.0 and low < 15.0, (comm, high, low)
