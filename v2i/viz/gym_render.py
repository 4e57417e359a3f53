"""Rendering of the gymnasium environments (``render_mode="rgb_array"`` or ``"human"``).

The environment's Simulation writes its trace to a
:class:`~v2i.viz.animate.Recorder`; :class:`EnvRenderer` draws the frame of
now with the one :class:`~v2i.viz.render.Renderer`. ``"human"`` shows the
frames in a matplotlib window and needs a display (``DISPLAY`` or
``WAYLAND_DISPLAY`` on Linux); without one it raises
:class:`~v2i.errors.BackendUnavailable` naming ``rgb_array`` instead.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from ..errors import BackendUnavailable, ConfigError
from .animate import Recorder
from .render import Renderer, radio_range

RENDER_MODES = ("rgb_array", "human")


def check_mode(mode: str | None) -> None:
    """Raise ConfigError for an unknown ``mode``, BackendUnavailable for ``human`` without a display."""
    if mode is not None and mode not in RENDER_MODES:
        raise ConfigError(f"render_mode must be one of {', '.join(RENDER_MODES)} or None, got {mode!r}")
    if mode == "human" and not has_display():
        raise BackendUnavailable(
            "render_mode='human' needs a display (none found: DISPLAY is not set); use render_mode='rgb_array'"
        )


def has_display() -> bool:
    """Whether a window can be shown (on Linux: ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


class EnvRenderer:
    """Draws an environment's Simulation; one per episode's network (the drawing is reused)."""

    def __init__(self, mode: str) -> None:
        self.mode = mode
        self.recorder = Recorder()
        self._r: Renderer | None = None
        self._window = None

    def new_episode(self) -> Recorder:
        """A fresh :class:`~v2i.viz.animate.Recorder` for the episode's trace."""
        self.recorder = Recorder()
        return self.recorder

    def draw(self, sim) -> np.ndarray:
        """The scene of ``sim`` now as an (H, W, 3) uint8 array (also shown in a window in ``human`` mode)."""
        if self._r is None:
            net = sim.scenario.network
            rsus = [net.junctions[k].id for k in sim.equipped_idx.tolist()] if sim.v2i_active else []
            self._r = Renderer(net, rsus=rsus, radio_range=radio_range(sim.comm, sim.params))
        img = self._r.draw(self.recorder.frame(sim))
        if self.mode == "human":
            self._show(img)
        return img

    def _show(self, img: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            fig, ax = plt.subplots()
            ax.set_axis_off()
            self._window = (fig, ax.imshow(img))
        else:
            self._window[1].set_data(img)
        self._window[0].canvas.draw_idle()
        plt.pause(0.001)

    def close(self) -> None:
        """Close the figure and the window, if any."""
        if self._r is not None:
            self._r.close()
            self._r = None
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
