"""The renderer: lights drawn in their colours where they are, frames that follow the run."""

from __future__ import annotations

import numpy as np

from v2i.scenarios import manhattan_grid, single_junction
from v2i.simulation import Simulation
from v2i.traffic.base import VehicleStates
from v2i.viz.animate import Recorder
from v2i.viz.render import ELECTED_RGB, EQUIPPED_RGB, LIGHT_RGB, Frame, Renderer, light_positions


def _colour_at(img, rc, half=1):
    r, c = rc
    patch = img[r - half : r + half + 1, c - half : c + half + 1].reshape(-1, 3).astype(float) / 255.0
    return np.median(patch, axis=0)


def _close(rgb, ref, tol=0.15):
    return bool(np.all(np.abs(np.asarray(rgb) - np.asarray(ref)) <= tol))


def _vehicle(vid, x, y, edge, equipped=True):
    f = np.array
    return VehicleStates(
        id=f([vid], np.int64),
        x=f([x]),
        y=f([y]),
        speed=f([5.0]),
        edge=f([edge], np.int32),
        pos=f([100.0]),
        equipped=f([equipped]),
        depart_time=f([0.0]),
    )


def test_lights_show_their_colours_where_the_lights_are():
    net = single_junction().network
    r = Renderer(net)
    where = {k: r.to_pixel(*xy) for k, xy in r._lights.items()}
    assert set(where) == {("C", "W2C"), ("C", "S2C")}
    for w, s in (("G", "r"), ("r", "G"), ("y", "r")):
        img = r.draw(Frame(t=0.0, vehicles=VehicleStates.empty(), lights={"C": {"W2C": w, "S2C": s}}))
        assert _close(_colour_at(img, where[("C", "W2C")]), LIGHT_RGB[w])
        assert _close(_colour_at(img, where[("C", "S2C")]), LIGHT_RGB[s])
    r.close()


def test_grid_lights_each_in_its_place():
    net = manhattan_grid().network
    r = Renderer(net, dpi=150)
    lights = {j.id: {e: ("G" if k % 2 == 0 else "r") for k, e in enumerate(j.incoming)} for j in net.junctions}
    img = r.draw(Frame(t=0.0, vehicles=VehicleStates.empty(), lights=lights))
    for (jid, e), xy in r._lights.items():
        assert _close(_colour_at(img, r.to_pixel(*xy), half=0), LIGHT_RGB[lights[jid][e]]), (jid, e)
    r.close()


def test_vehicle_colours_equipped_and_elected():
    net = single_junction().network
    w = net.edge_index["W2C"]
    e = net.edges[w]
    x, y = e.point_at(100.0)
    r = Renderer(net, dpi=150)
    off = r._nrm[w]
    rc = r.to_pixel(float(x + off[0]), float(y + off[1]))
    vs = _vehicle(7, float(x), float(y), w)
    img = r.draw(Frame(t=1.0, vehicles=vs, lights={}))
    assert _close(_colour_at(img, rc, half=0), EQUIPPED_RGB)
    img = r.draw(Frame(t=1.0, vehicles=vs, lights={}, elected={"C": 7}))
    assert _close(_colour_at(img, rc, half=0), ELECTED_RGB)
    r.close()


def test_frames_of_a_run_change_over_time_and_follow_its_lights():
    sc = single_junction(demand=900, duration=120, penetration=0.5)
    rec = Recorder()
    sim = Simulation(sc, traffic="ca", controller="fixed", seed=0, trace=rec, comm="ideal")
    r = Renderer(sc.network)
    where = {
        k: r.to_pixel(*xy)
        for k, xy in light_positions(sc.network, side=2.2 * r._side, setback=0.02 * r._extent).items()
    }
    frames, shown = [], []
    while sim.time < 120 - 1e-9:
        sim.step()
        if int(round(sim.time)) % 20 == 0:
            frames.append(r.draw(rec.frame(sim)))
            shown.append(dict(rec.lights["C"]))
    sim.close()
    assert len(frames) == 6
    assert all((a != b).any() for a, b in zip(frames, frames[1:]))
    colours = set()
    for img, st in zip(frames, shown):
        for e, c in st.items():
            if c != "r":
                colours.add(c)
            # a vehicle may sit on a light; the light's own colour or a vehicle's
            got = _colour_at(img, where[("C", e)], half=0)
            assert _close(got, LIGHT_RGB[c]) or _close(got, EQUIPPED_RGB, 0.25) or got.std() < 0.05
    assert "G" in colours
    r.close()
