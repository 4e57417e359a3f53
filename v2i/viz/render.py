"""One top-down renderer for every traffic backend, from backend-neutral states.

A :class:`Frame` is what a run shows at one instant: the vehicles
(:class:`~v2i.traffic.base.VehicleStates` columns), every light's colours,
the elected vehicle of each junction and the V2I links in use (RSU to
connected vehicle). :class:`Renderer` draws frames with matplotlib on the
headless Agg canvas (no display needed) and returns RGB arrays; the roads are
drawn once, each frame only moves the artists.

Drawing: roads grey (wider with more lanes); vehicles as dots, blue when
equipped, light grey when not, orange with a black edge when elected; each
light as a disc just before the stop line of its approach, in its colour
(green, yellow, red). Each direction of a street is drawn a little to the
right of its centre line, so both directions of a two-way street show. Each RSU (equipped junction) as a black square with its
radio range as a dashed circle and a thin line to every vehicle in its map.
"""

from __future__ import annotations

import math

import attrs
import numpy as np

from ..traffic.base import VehicleStates

#: RGB (0-1) of each light colour, and of the vehicles.
LIGHT_RGB = {"G": (0.0, 0.75, 0.0), "y": (1.0, 0.8, 0.0), "r": (0.9, 0.0, 0.0)}
EQUIPPED_RGB = (0.12, 0.38, 0.85)
UNEQUIPPED_RGB = (0.62, 0.62, 0.62)
ELECTED_RGB = (1.0, 0.5, 0.0)
ROAD_RGB = (0.8, 0.8, 0.8)
#: Shares of the drawing's extent: how far right of its centre line each
#: direction is drawn (two-way streets show both), and how far before the
#: stop line a light sits.
SIDE_SHARE = 0.006
SETBACK_SHARE = 0.02


@attrs.frozen(kw_only=True)
class Frame:
    """What a run shows at time ``t``.

    Attributes
    ----------
    t : float
        s.
    vehicles : VehicleStates
    lights : dict
        Junction id -> {incoming edge id -> ``"G"``/``"y"``/``"r"``}.
    elected : dict
        Junction id -> id (trip row) of its elected vehicle.
    links : dict
        Junction id -> ids (trip rows) of the vehicles in its RSU's map.
    """

    t: float
    vehicles: VehicleStates
    lights: dict
    elected: dict = attrs.field(factory=dict)
    links: dict = attrs.field(factory=dict)


def right_normals(network) -> np.ndarray:
    """(n_edges, 2) unit vectors to the right of each edge's overall direction."""
    out = np.zeros((len(network.edges), 2))
    for i, e in enumerate(network.edges):
        (x0, y0), (x1, y1) = e.shape[0], e.shape[-1]
        d = math.hypot(x1 - x0, y1 - y0) or 1.0
        out[i] = ((y1 - y0) / d, -(x1 - x0) / d)
    return out


def light_positions(network, side: float = 0.0, setback: float = 8.0) -> dict[tuple[str, str], tuple[float, float]]:
    """(junction id, incoming edge id) -> (x, y) in m where that approach's light is drawn.

    ``setback`` m before the stop line, ``side`` m to the right of the centre line.
    """
    nrm = right_normals(network)
    out = {}
    for j in network.junctions:
        for eid in j.incoming:
            i = network.edge_index[eid]
            e = network.edges[i]
            x, y = e.point_at(max(e.length - min(setback, 0.5 * e.length), 0.0))
            out[(j.id, eid)] = (float(x + side * nrm[i, 0]), float(y + side * nrm[i, 1]))
    return out


class Renderer:
    """Draws :class:`Frame` s of one network to RGB arrays (matplotlib, Agg).

    Parameters
    ----------
    network : Network
    rsus : sequence of str
        Ids of the equipped junctions (drawn with their RSU).
    radio_range : float, optional
        m, radius of the dashed circle around each RSU (none if ``None`` or infinite).
    junction : str, optional
        Zoom on this junction (the area within ``zoom`` m of it).
    zoom : float
        m, half-width of the zoomed area.
    size : (float, float)
        Figure size in inches (at ``dpi``).
    dpi : int
    title : str
        Prefix of the title (the time follows).
    """

    def __init__(
        self,
        network,
        *,
        rsus=(),
        radio_range: float | None = None,
        junction: str | None = None,
        zoom: float = 350.0,
        size: tuple[float, float] = (6.0, 6.0),
        dpi: int = 100,
        title: str = "",
    ) -> None:
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure

        self.net = network
        self.title = title
        self.fig = Figure(figsize=size, dpi=dpi)
        FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_axes((0.02, 0.02, 0.96, 0.9))
        ax.set_aspect("equal")
        ax.set_axis_off()
        xmin, ymin, xmax, ymax = network.bounds()
        if junction is not None:
            j = network.junction(junction)
            xmin, xmax, ymin, ymax = j.x - zoom, j.x + zoom, j.y - zoom, j.y + zoom
        self._extent = max(xmax - xmin, ymax - ymin, 1.0)
        pad = 0.03 * self._extent
        ax.set_xlim(xmin - pad, xmax + pad)
        ax.set_ylim(ymin - pad, ymax + pad)
        self._side = SIDE_SHARE * self._extent
        self._nrm = right_normals(network) * self._side
        segs = [np.asarray(e.shape, dtype=float) + self._nrm[i] for i, e in enumerate(network.edges)]
        widths = [1.0 + 1.0 * e.lanes for e in network.edges]
        ax.add_collection(LineCollection(segs, colors=[ROAD_RGB], linewidths=widths, zorder=1, capstyle="butt"))
        self._lights = light_positions(network, side=2.2 * self._side, setback=SETBACK_SHARE * self._extent)
        keys = list(self._lights)
        self._light_keys = keys
        lp = np.array([self._lights[k] for k in keys]).reshape(-1, 2)
        self._light_art = ax.scatter(
            lp[:, 0],
            lp[:, 1],
            s=self._px(0.012 * self._extent),
            c=[LIGHT_RGB["r"]] * len(keys),
            edgecolors="black",
            linewidths=0.4,
            zorder=5,
        )
        self.rsus = [network.junction(r) for r in rsus]
        self._rsu_xy = {j.id: (j.x, j.y) for j in self.rsus}
        if self.rsus:
            xy = np.array([[j.x, j.y] for j in self.rsus])
            ax.scatter(xy[:, 0], xy[:, 1], marker="s", s=self._px(0.01 * self._extent), c="black", zorder=6)
            if radio_range is not None and math.isfinite(radio_range):
                from matplotlib.patches import Circle

                for j in self.rsus:
                    ax.add_patch(
                        Circle(
                            (j.x, j.y),
                            radio_range,
                            fill=False,
                            ls="--",
                            lw=0.6,
                            color=EQUIPPED_RGB,
                            alpha=0.6,
                            zorder=2,
                        )
                    )
        self._link_art = LineCollection([], colors=[EQUIPPED_RGB], linewidths=0.5, alpha=0.5, zorder=3)
        ax.add_collection(self._link_art)
        self._veh_art = ax.scatter([], [], s=self._px(5.0), zorder=4)
        self._title = ax.set_title("", fontsize=9)
        self.fig.canvas.draw()  # fixes the axes box (equal aspect), so to_pixel holds from the start

    def _px(self, metres: float) -> float:
        """Marker area (points^2) of a disc about ``metres`` across, never invisibly small."""
        w_in = self.fig.get_size_inches()[0] * 0.96
        pts = metres / self._extent * w_in * 72.0
        return max(pts, 3.0) ** 2

    def draw(self, frame: Frame) -> np.ndarray:
        """The frame as an (H, W, 3) uint8 RGB array."""
        vs = frame.vehicles
        n = len(vs)
        xy = np.column_stack([vs.x, vs.y]) + self._nrm[np.asarray(vs.edge)] if n else np.zeros((0, 2))
        rgb = np.where(np.asarray(vs.equipped, bool)[:, None], EQUIPPED_RGB, UNEQUIPPED_RGB) if n else np.zeros((0, 3))
        elected = np.isin(vs.id, np.fromiter(frame.elected.values(), dtype=np.int64)) if n else np.zeros(0, bool)
        if n:
            rgb[elected] = ELECTED_RGB
        size = np.where(elected, self._px(max(12.0, 0.008 * self._extent)), self._px(5.0)) if n else np.zeros(0)
        self._veh_art.set_offsets(xy)
        self._veh_art.set_facecolors(rgb)
        self._veh_art.set_sizes(size)
        self._veh_art.set_edgecolors(
            np.where(elected[:, None], (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0)) if n else np.zeros((0, 4))
        )
        colours = [LIGHT_RGB[frame.lights.get(j, {}).get(e, "r")] for j, e in self._light_keys]
        self._light_art.set_facecolors(colours)
        segs = []
        if n and frame.links:
            row = {int(i): k for k, i in enumerate(vs.id.tolist())}
            for jid, ids in frame.links.items():
                if jid not in self._rsu_xy:
                    continue
                jx, jy = self._rsu_xy[jid]
                for i in np.asarray(ids).tolist():
                    k = row.get(int(i))
                    if k is not None:
                        segs.append([(jx, jy), (xy[k, 0], xy[k, 1])])
        self._link_art.set_segments(segs)
        self._title.set_text(
            f"{self.title}t = {frame.t:.0f} s   {n} vehicles, "
            f"{int(np.asarray(vs.equipped, bool).sum())} equipped, {len(frame.elected)} elected"
        )
        self.fig.canvas.draw()
        buf = np.asarray(self.fig.canvas.buffer_rgba())
        return np.ascontiguousarray(buf[:, :, :3])

    def to_pixel(self, x: float, y: float) -> tuple[int, int]:
        """(row, column) of the point (x, y) m in the arrays :meth:`draw` returns."""
        h = self.fig.canvas.get_width_height()[1]
        px, py = self.ax.transData.transform((x, y))
        return int(round(h - py)), int(round(px))

    def close(self) -> None:
        """Clear the figure."""
        self.fig.clf()


def radio_range(comm, params) -> float | None:
    """m, the range to draw around an RSU: the channel's own, else the application's connect distance."""
    r = getattr(comm, "range_m", None)
    if isinstance(r, (int, float)) and math.isfinite(r):
        return float(r)
    prop = getattr(comm, "prop", None)
    if prop is not None and hasattr(prop, "range_m"):
        try:
            return float(prop.range_m(params.tx_power_dbm, params.sensitivity_dbm, tx_is_rsu=False, rx_is_rsu=True))
        except Exception:  # a model whose range is not a single figure: draw none
            pass
    d = getattr(params, "connect_distance", math.inf)
    return float(d) if math.isfinite(d) else None
