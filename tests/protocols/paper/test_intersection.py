"""The RSU's view of vehicles: speeds of moving vehicles are not lost between GPS fixes."""

from v2i.scenarios import single_junction
from v2i.simulation import Simulation


def test_moving_vehicles_are_seen_moving():
    sim = Simulation(single_junction(400, 1.0, duration=100), seed=0, comm="ideal")
    for _ in range(30):
        sim.step()
    kv = sim.protocol.known_vehicles(0, sim.time)
    truth = sim.vehicles()
    moving = [
        (v, truth.speed[truth.id == vid][0]) for vid, v in zip(kv.id, kv.speed) if truth.speed[truth.id == vid][0] > 5.0
    ]
    assert moving, "the scenario should have moving vehicles near the junction"
    # A report carries the speed of the last GPS fix (at most one step old).
    for reported, now in moving:
        assert reported > 0.0 and abs(reported - now) <= 2.5 + 1e-9
    sim.close()
