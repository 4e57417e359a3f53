"""Build a SUMO network from a backend-neutral :class:`~v2i.scenario.Network`.

The network is written as SUMO *plain XML* (nodes, edges, connections) and
compiled by ``netconvert`` into a ``.net.xml``; the open-loop programs of the
junctions are then written as a ``tlLogic`` file that names every controlled
link by its index and merged by a second ``netconvert`` pass. Plain-XML formats:
https://sumo.dlr.de/docs/Networks/PlainXML.html (node types, ``spreadType``,
``<connection from to/>``, ``<tlLogic>`` with ``<phase duration state/>``);
the ``tlLogic`` file schema (``data/xsd/tllogic_file.xsd``) lets a program be
loaded with ``--tllogic-files``.

The result is cached in a content-addressed directory: its name is the hash of
the plain XML, the netconvert options, SUMO's version and :data:`BUILD_VERSION`,
so the same network is built once per machine and a changed network can never
pick up a stale build. The cache root is ``$V2I_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/v2i/sumo`` (``~/.cache/v2i/sumo``).

SUMO's binaries come from the ``eclipse-sumo`` wheel (the ``sumo`` package sets
``SUMO_HOME`` to its own directory on import), so no system SUMO is needed.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import attrs

from ..errors import BackendUnavailable, ConfigError
from ..scenario import Network

#: Bump when the generated XML or the metadata layout changes (invalidates caches).
BUILD_VERSION = "2"

#: netconvert options of every build. Why each one:
#:
#: * ``offset.disable-normalization``: keep the scenario's coordinates, so SUMO's
#:   positions are in the same frame as the Network (no shift to the origin);
#: * ``no-turnarounds``: U-turns only where ``connections`` asks for them (the
#:   Network's movement rule); explicit connections are written anyway;
#: * ``tls.ignore-internal-junction-jam``: no extra internal stop points, so a
#:   vehicle that entered on green clears the junction and the light alone
#:   decides who goes;
#: * ``junctions.join false`` / ``tls.join false``: one node is one junction.
NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--offset.disable-normalization",
    "true",
    "--no-turnarounds",
    "true",
    "--tls.ignore-internal-junction-jam",
    "true",
    "--junctions.join",
    "false",
    "--tls.join",
    "false",
    "--no-warnings",
    "true",
)


def sumo_home() -> Path:
    """Directory of the SUMO installation of the ``eclipse-sumo`` wheel.

    Raises
    ------
    BackendUnavailable
        When the wheel is not installed.
    """
    try:
        import sumo  # the eclipse-sumo wheel; sets SUMO_HOME if unset
    except ImportError as e:  # pragma: no cover - a core dependency
        raise BackendUnavailable(
            "the SUMO backend needs the eclipse-sumo wheel: pip install eclipse-sumo libsumo sumolib"
        ) from e
    return Path(sumo.SUMO_HOME)


def binary(name: str) -> Path:
    """Path of SUMO tool ``name`` (``netconvert``, ``sumo``, ``sumo-gui``)."""
    path = sumo_home() / "bin" / name
    if not path.exists():
        exe = path.with_suffix(".exe")
        if exe.exists():
            return exe
        raise BackendUnavailable(f"SUMO tool {name!r} not found in {path.parent} (reinstall eclipse-sumo)")
    return path


def sumo_version() -> str:
    """The installed ``eclipse-sumo`` version (``"unknown"`` without package metadata)."""
    try:
        import importlib.metadata

        return importlib.metadata.version("eclipse-sumo")
    except Exception:  # pragma: no cover - metadata missing in odd installs
        return "unknown"


def cache_root() -> Path:
    """Root of the build cache (``$V2I_CACHE_DIR`` or the user's cache dir)."""
    env = os.environ.get("V2I_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "v2i" / "sumo"


# -- plain XML ----------------------------------------------------------------


def _f(x: float) -> str:
    return f"{x:.3f}"


def plain_xml(network: Network) -> dict[str, str]:
    """The plain-XML files (name -> text) describing ``network``.

    Signalised junctions become ``traffic_light`` nodes (the TLS has the node's
    id); other nodes are left to netconvert's guess (``priority``, or
    ``dead_end`` at the boundary). A one-way edge is laid out with
    ``spreadType="center"`` so its lanes run on the edge's own line (positions
    then match the Network's geometry); an edge with a reverse twin keeps the
    default ``right`` so the two carriageways do not overlap.
    """
    tls = {j.id for j in network.junctions}
    nodes = ["<nodes>"]
    for n in network.nodes:
        kind = ' type="traffic_light" tlType="static"' if n.id in tls else ""
        nodes.append(f'  <node id={quoteattr(n.id)} x="{_f(n.x)}" y="{_f(n.y)}"{kind}/>')
    nodes.append("</nodes>")
    pairs = {(e.from_node, e.to_node) for e in network.edges}
    edges = ["<edges>"]
    for e in network.edges:
        spread = "right" if (e.to_node, e.from_node) in pairs else "center"
        shape = " ".join(f"{_f(x)},{_f(y)}" for x, y in e.shape)
        edges.append(
            f"  <edge id={quoteattr(e.id)} from={quoteattr(e.from_node)} to={quoteattr(e.to_node)} "
            f'numLanes="{e.lanes}" speed="{e.speed_limit:.4f}" shape="{shape}" spreadType="{spread}"/>'
        )
    edges.append("</edges>")
    cons = ["<connections>"]
    for a, b in network.movements:
        cons.append(f"  <connection from={quoteattr(network.edges[a].id)} to={quoteattr(network.edges[b].id)}/>")
    cons.append("</connections>")
    return {
        "net.nod.xml": "\n".join(nodes) + "\n",
        "net.edg.xml": "\n".join(edges) + "\n",
        "net.con.xml": "\n".join(cons) + "\n",
    }


def _programs(network: Network) -> str:
    """Extra content hashed with the plain XML: the junctions' programs."""
    rows = []
    for j in network.junctions:
        rows.append([j.id, j.offset, [[sorted(p.green), p.duration, p.yellow, p.all_red] for p in j.phases]])
    return json.dumps(rows, sort_keys=True)


def network_hash(network: Network, options: tuple[str, ...] = ()) -> str:
    """Content hash of everything the build depends on (hex, 24 chars).

    ``options`` are netconvert options beyond :data:`NETCONVERT_OPTIONS`;
    without any, the hash is the one of every earlier build.
    """
    h = hashlib.sha256()
    for name, text in sorted(plain_xml(network).items()):
        h.update(name.encode())
        h.update(text.encode())
    h.update(_programs(network).encode())
    h.update(json.dumps([NETCONVERT_OPTIONS, sumo_version(), BUILD_VERSION]).encode())
    if options:
        h.update(json.dumps(list(options)).encode())
    return h.hexdigest()[:24]


# -- the build ----------------------------------------------------------------


@attrs.frozen(kw_only=True)
class BuiltNet:
    """A compiled network in the cache.

    Attributes
    ----------
    directory : Path
    net_file : Path
        The ``.net.xml`` to load.
    meta : dict
        ``lanes``: SUMO lane id -> ``[edge index, a, b]`` with the Network
        position of a vehicle at lane position ``p`` being ``a + b * p`` (for
        internal lanes, the edge the vehicle is heading into); ``links``:
        junction id -> list, per link index, of ``[incoming edge id, green
        char]`` (``G`` priority, ``g`` permissive, from the link's phase).
    """

    directory: Path
    net_file: Path
    meta: dict


def _run(cmd: list[str], what: str, cwd: Path) -> None:
    try:
        proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600)
    except OSError as e:
        raise BackendUnavailable(f"cannot run netconvert ({cmd[0]}): {e}") from e
    if proc.returncode != 0:
        msg = " ".join((proc.stderr or proc.stdout).strip().split())
        raise ConfigError(f"netconvert failed on {what}: {msg[:800]}")


def build(network: Network, *, what: str = "the scenario network", options: tuple[str, ...] = ()) -> BuiltNet:
    """Compile ``network`` with netconvert, or return the cached build.

    Parameters
    ----------
    network : Network
    what : str
        Name of the network's source, for error messages.
    options : tuple of str
        netconvert options appended to :data:`NETCONVERT_OPTIONS` in both passes
        (:class:`~v2i.traffic.sumo.SumoNetOptions`); part of the cache key.

    Raises
    ------
    ConfigError
        netconvert refused the network (its message is included).
    """
    options = tuple(options)
    key = network_hash(network, options)
    root = cache_root()
    final = root / key
    if (final / "meta.json").exists() and (final / "net.net.xml").exists():
        return BuiltNet(
            directory=final, net_file=final / "net.net.xml", meta=json.loads((final / "meta.json").read_text())
        )
    root.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=root))
    try:
        files = plain_xml(network)
        for name, text in files.items():
            (work / name).write_text(text)
        netconvert = str(binary("netconvert"))
        _run(
            [
                netconvert,
                "-n",
                "net.nod.xml",
                "-e",
                "net.edg.xml",
                "-x",
                "net.con.xml",
                *NETCONVERT_OPTIONS,
                *options,
                "-o",
                "stage1.net.xml",
            ],
            what,
            work,
        )
        tll, meta = _tls_programs(network, work / "stage1.net.xml", what)
        (work / "net.tll.xml").write_text(tll)
        _run(
            [
                netconvert,
                "--sumo-net-file",
                "stage1.net.xml",
                "--tllogic-files",
                "net.tll.xml",
                *NETCONVERT_OPTIONS,
                *options,
                "-o",
                "net.net.xml",
            ],
            what,
            work,
        )
        meta["lanes"] = _lane_map(network, work / "net.net.xml")
        (work / "stage1.net.xml").unlink()
        (work / "meta.json").write_text(json.dumps(meta))
        try:
            os.replace(work, final)  # atomic: a concurrent builder of the same key just loses the race
        except OSError:
            shutil.rmtree(work, ignore_errors=True)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return BuiltNet(directory=final, net_file=final / "net.net.xml", meta=json.loads((final / "meta.json").read_text()))


def _read_net(path: Path):
    import sumolib

    return sumolib.net.readNet(str(path), withInternal=True, withPrograms=True)


def _tls_programs(network: Network, stage1: Path, what: str) -> tuple[str, dict]:
    """The ``tlLogic`` file of the junctions' programs over netconvert's link indices.

    A link is green in the phase whose ``green`` set holds its incoming edge.
    In a phase with one green approach every green link is ``G`` (priority:
    nothing it could conflict with is green). In a phase with several green
    approaches, left turns and U-turns are ``g`` (they yield to the opposing
    flow) and the rest ``G``, as netconvert's own programs do.
    """
    net = _read_net(stage1)
    out = ["<tlLogics>"]
    links: dict[str, list[list[str]]] = {}
    for j in network.junctions:
        try:
            tls = net.getTLS(j.id)
        except KeyError:
            raise ConfigError(f"{what}: netconvert built no traffic light at junction {j.id!r}") from None
        conns = tls.getConnections()  # [inLane, outLane, linkIndex]
        n = 1 + max((c[2] for c in conns), default=-1)
        edge_of = [""] * n
        dir_of = ["s"] * n
        for in_lane, out_lane, idx in conns:
            edge_of[idx] = in_lane.getEdge().getID()
            for c in in_lane.getOutgoing():
                if c.getToLane() is out_lane:
                    dir_of[idx] = c.getDirection()
        unknown = sorted({e for e in edge_of if e and e not in j.incoming})
        if unknown:
            raise ConfigError(f"{what}: junction {j.id!r} controls links from {unknown}, not among its approaches")
        green_char = ["r"] * n
        states = []
        for ph in j.phases:
            several = len(ph.green) > 1
            g = ["r"] * n
            for i in range(n):
                if edge_of[i] in ph.green:
                    g[i] = "g" if several and dir_of[i] in ("l", "L", "t") else "G"
                    green_char[i] = g[i]
            y = ["y" if c != "r" else "r" for c in g]
            states.append((ph.duration, "".join(g)))
            if ph.yellow > 0:
                states.append((ph.yellow, "".join(y)))
            if ph.all_red > 0:
                states.append((ph.all_red, "r" * n))
        links[j.id] = [[edge_of[i], green_char[i]] for i in range(n)]
        out.append(f'  <tlLogic id={quoteattr(j.id)} type="static" programID="0" offset="{_f(j.offset)}">')
        for dur, state in states:
            out.append(f'    <phase duration="{_f(dur)}" state="{state}"/>')
        out.append("  </tlLogic>")
        for in_lane, out_lane, idx in conns:
            out.append(
                f"  <connection from={quoteattr(in_lane.getEdge().getID())} to={quoteattr(out_lane.getEdge().getID())} "
                f'fromLane="{in_lane.getIndex()}" toLane="{out_lane.getIndex()}" tl={quoteattr(j.id)} linkIndex="{idx}"/>'
            )
    out.append("</tlLogics>")
    return "\n".join(out) + "\n", {"links": links}


def _project(shape: list[tuple[float, float]], p: tuple[float, float]) -> float:
    """Distance along polyline ``shape`` of the point closest to ``p``, m."""
    best, best_s, run = math.inf, 0.0, 0.0
    for (x0, y0), (x1, y1) in zip(shape[:-1], shape[1:]):
        dx, dy = x1 - x0, y1 - y0
        seg2 = dx * dx + dy * dy
        t = 0.0 if seg2 == 0 else max(0.0, min(1.0, ((p[0] - x0) * dx + (p[1] - y0) * dy) / seg2))
        d = math.hypot(x0 + t * dx - p[0], y0 + t * dy - p[1])
        if d < best:
            best, best_s = d, run + t * math.sqrt(seg2)
        run += math.sqrt(seg2)
    return best_s


def lane_map(network: Network, net_file: Path) -> dict[str, list]:
    """:func:`_lane_map` of a net file that is not a build (a user's own net), cached per process."""
    key = (str(Path(net_file).resolve()), os.path.getmtime(net_file), tuple(e.id for e in network.edges))
    hit = _LANE_MAPS.get(key)
    if hit is None:
        hit = _LANE_MAPS[key] = _lane_map(network, Path(net_file))
    return hit


_LANE_MAPS: dict[tuple, dict[str, list]] = {}


def _lane_map(network: Network, net_file: Path) -> dict[str, list]:
    """SUMO lane id -> [edge index, a, b]: Network position = a + b * lane position.

    A normal lane starts and ends inside the junction areas that netconvert
    cuts out, so its start projects a few metres into the Network edge; the
    map stretches the lane onto the part of the edge it covers. An internal
    lane (inside a junction) belongs to the edge it leads to, and its entry
    is ``[edge, 0, 0, a]``: a vehicle on it is placed at the projection of its
    position on that edge's first segment, clipped to ``[0, a]`` (the part of
    the edge inside the junction).
    """
    net = _read_net(net_file)
    idx = network.edge_index
    lanes: dict[str, list] = {}
    for e in network.edges:
        edge = net.getEdge(e.id)
        shape_len = sum(math.dist(p, q) for p, q in zip(e.shape[:-1], e.shape[1:]))
        scale = e.length / shape_len if shape_len > 0 else 1.0
        for lane in edge.getLanes():
            pts = lane.getShape()
            a = _project(list(e.shape), pts[0]) * scale
            z = _project(list(e.shape), pts[-1]) * scale
            length = lane.getLength()
            lanes[lane.getID()] = [idx[e.id], a, (z - a) / length if length > 0 else 0.0]
    for edge in net.getEdges(withInternal=True):
        if not edge.getID().startswith(":"):
            continue
        for lane in edge.getLanes():
            nxt = lane
            for _ in range(8):  # an internal lane may continue on a second internal lane
                outs = nxt.getOutgoing()
                if not outs:
                    break
                nxt = outs[0].getToLane()
                if not nxt.getID().startswith(":"):
                    break
            target = lanes.get(nxt.getID())
            if target is None:
                continue
            # Internal: [edge, 0, 0, a of the edge]; the backend projects the
            # vehicle's position onto the edge's first segment, within [0, a].
            lanes[lane.getID()] = [target[0], 0.0, 0.0, target[1]]
    return lanes
