"""Third-party plug-ins through the entry-point group ``v2i.plugins``.

A package registers backends or controllers by declaring, in its
``pyproject.toml``::

    [project.entry-points."v2i.plugins"]
    mything = "mypackage.v2i_plugin:register"

where ``register(registries)`` receives a :class:`Registries` and adds its
entries (``registries.traffic["name"] = Factory``, likewise ``comm`` and
``controllers``). Plug-ins load once, the first time a name is looked up in
a registry or the CLI starts; a plug-in that fails to load is reported with
its name, never silently skipped.
"""

from __future__ import annotations

from importlib import metadata

import attrs

from .errors import V2IError

GROUP = "v2i.plugins"
_loaded = False


@attrs.frozen
class Registries:
    """The registries a plug-in may add to."""

    traffic: dict
    comm: dict
    controllers: dict


def load_plugins(force: bool = False) -> list[str]:
    """Load every ``v2i.plugins`` entry point (once); return their names."""
    global _loaded
    if _loaded and not force:
        return []
    _loaded = True
    from . import comm, control, traffic

    regs = Registries(traffic=traffic.BACKENDS, comm=comm.BACKENDS, controllers=control.CONTROLLERS)
    names = []
    for ep in metadata.entry_points(group=GROUP):
        try:
            ep.load()(regs)
        except Exception as e:
            raise V2IError(f"plug-in {ep.name!r} ({ep.value}) failed to load: {e}") from e
        names.append(ep.name)
    return names
