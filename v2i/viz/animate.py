"""Animations of a run: ``v2i animate`` and :func:`animate`.

A :class:`Recorder` follows a :class:`~v2i.simulation.Simulation` through its
trace (the ``signal`` and ``election`` records it writes) and reads the
vehicles and the RSU maps when a frame is due; :func:`animate` runs the
simulation, renders every due frame with :class:`~v2i.viz.render.Renderer`
(a progress bar on stderr while it does, on a terminal) and writes a GIF (Pillow,
through imageio) or an MP4 (``pip install 'v2i[video]'`` for imageio-ffmpeg).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ..errors import BackendUnavailable, ConfigError
from .render import Frame, Renderer, radio_range

FORMATS = (".gif", ".mp4")


def check_output(path: str | os.PathLike, formats=FORMATS, what: str = "--out") -> Path:
    """The output path, if its format is known and it can be written (ConfigError otherwise)."""
    from ..resolve import check_output_path

    p = Path(path)
    if p.suffix.lower() not in formats:
        raise ConfigError(
            f"{what} {str(path)!r}: unknown output format {p.suffix or '(none)'!r} (use {', '.join(formats)})"
        )
    return check_output_path(p, what)


def check_window(t_from: float | None, t_to: float | None, duration: float) -> tuple[float, float]:
    """(from, to) in s within the run (ConfigError for an empty, inverted or outside window)."""
    a = 0.0 if t_from is None else float(t_from)
    b = duration if t_to is None else float(t_to)
    if not (math.isfinite(a) and a >= 0):
        raise ConfigError(f"--from must be a time >= 0 s, got {t_from!r}")
    if not math.isfinite(b):
        raise ConfigError(f"--to must be a finite time, got {t_to!r}")
    if t_to is None and a >= duration:
        raise ConfigError(f"--from {a:g} s is not before the end of the run ({duration:g} s)")
    if b <= a:
        raise ConfigError(f"the time window --from {a:g} --to {b:g} is empty or inverted (--to must exceed --from)")
    if a >= duration:
        raise ConfigError(f"--from {a:g} s is not before the end of the run ({duration:g} s)")
    return a, min(b, duration)


def check_rates(fps: float, every: float) -> None:
    """ConfigError unless the video's frames per second and the frame interval (s) are finite and > 0."""
    if not (fps > 0 and math.isfinite(fps)):
        raise ConfigError(f"--fps must be a number > 0, got {fps!r}")
    if not (every > 0 and math.isfinite(every)):
        raise ConfigError(f"--every must be a number of seconds > 0, got {every!r}")


class Recorder:
    """A trace sink for a Simulation that keeps the current lights and elected vehicles.

    Pass it as ``Simulation(trace=recorder)``; lines written to it are also
    copied to ``tee`` (a text file) when given.
    """

    def __init__(self, tee=None) -> None:
        self.lights: dict[str, dict[str, str]] = {}
        self.elected: dict[str, int] = {}
        self.tee = tee

    def write(self, text: str) -> int:
        """Read trace lines ``text`` (JSON records) into the current lights and elections; return its length."""
        if self.tee is not None:
            self.tee.write(text)
        for line in text.splitlines():
            if not line.strip():
                continue
            rec = json.loads(line)
            if rec.get("kind") == "signal":
                self.lights[rec["junction"]] = dict(rec["state"])
            elif rec.get("kind") == "election":
                self.elected[rec["junction"]] = int(rec["vehicle"])
        return len(text)

    def flush(self) -> None:
        """Flush ``tee`` if given."""
        if self.tee is not None:
            self.tee.flush()

    def frame(self, sim) -> Frame:
        """The frame of ``sim`` now."""
        vs = sim.vehicles()
        present = set(vs.id.tolist())
        elected = {j: v for j, v in self.elected.items() if v in present}
        return Frame(
            t=sim.time,
            vehicles=vs,
            lights={j: dict(s) for j, s in self.lights.items()},
            elected=elected,
            links=connected(sim),
        )


def connected(sim) -> dict[str, list[int]]:
    """Junction id -> vehicles in its RSU's map now (empty when the V2I protocol is not running)."""
    app = getattr(sim, "protocol", None)  # the V2I protocol holds the RSU maps
    if app is None or not getattr(sim, "v2i_active", False):
        return {}
    net = sim.scenario.network
    out = {}
    for k in sim.equipped_idx.tolist():
        known = app.known_vehicles(int(k), sim.time)
        out[net.junctions[k].id] = [int(i) for i in known.id.tolist()]
    return out


def write_video(path: Path, frames, fps: float) -> None:
    """Write RGB frames (an iterable of arrays) as a GIF or an MP4."""
    import imageio.v2 as imageio

    if path.suffix.lower() == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError as e:
            raise BackendUnavailable(
                "mp4 output needs imageio-ffmpeg: pip install 'v2i[video]' (or write a .gif)"
            ) from e
        w = imageio.get_writer(str(path), fps=fps, codec="libx264", macro_block_size=1)
    else:
        w = imageio.get_writer(str(path), mode="I", duration=1000.0 / fps, loop=0)
    try:
        for f in frames:
            w.append_data(f)
    finally:
        w.close()


def animate(
    sim,
    recorder: Recorder,
    out: str | os.PathLike,
    *,
    fps: float = 10.0,
    every: float = 1.0,
    t_from: float | None = None,
    t_to: float | None = None,
    junction: str | None = None,
    progress: bool = True,
    size: tuple[float, float] = (6.0, 6.0),
    dpi: int = 100,
    title: str = "",
) -> dict:
    """Run ``sim`` and write its animation to ``out`` (``.gif`` or ``.mp4``).

    Parameters
    ----------
    sim : Simulation
        Fresh (time 0), its trace written to ``recorder`` (see :func:`simulation_for`).
    recorder : Recorder
    out : path
    fps : float
        Frames per second of the video.
    every : float
        s of simulated time between frames (at least one step).
    t_from, t_to : float, optional
        s, the window drawn (default: the whole run); the run stops at ``t_to``.
    junction : str, optional
        Zoom on this junction.
    progress : bool
        A progress bar on stderr while frames render (drawn on a terminal only).

    Returns
    -------
    dict
        ``frames``, ``path``, ``from``, ``to``.
    """
    path = check_output(out)
    check_rates(fps, every)
    duration = sim.scenario.duration
    a, b = check_window(t_from, t_to, duration)
    if junction is not None:
        sim.scenario.network.junction(junction)  # ConfigError naming the valid ones
    net = sim.scenario.network
    rsus = [net.junctions[k].id for k in sim.equipped_idx.tolist()] if sim.v2i_active else []
    r = Renderer(
        net,
        rsus=rsus,
        radio_range=radio_range(sim.comm, sim.params),
        junction=junction,
        size=size,
        dpi=dpi,
        title=title,
    )
    dt = sim.scenario.step_length
    every = max(every, dt)
    times = [a + k * every for k in range(int(math.floor((b - a) / every + 1e-9)) + 1)]

    def frames():
        from ..experiments.progress import progress_bar

        bar = progress_bar(times, enabled=progress)
        bar.set_description_str("rendering frames")
        for t in bar:
            while sim.time < t - 1e-9:
                sim.step()
            yield r.draw(recorder.frame(sim))

    try:
        write_video(path, frames(), fps)
    finally:
        r.close()
        sim.close()
    return {"frames": len(times), "path": str(path), "from": a, "to": b}


def simulation_for(cfg, tee=None):
    """(Simulation of a RunConfig, the :class:`Recorder` its trace feeds; copied to ``tee`` if given)."""
    from ..resolve import make_simulation

    rec = Recorder(tee)
    return make_simulation(cfg, trace=rec), rec
