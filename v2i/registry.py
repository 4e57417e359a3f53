"""One registry class for every pluggable axis of v2i.

Traffic and comm backends, controllers, information sources, scenarios and
validation models are each a :class:`Registry`: names mapped to objects (a
class or a factory), registered directly or lazily (``"module:attribute"``,
imported on first lookup, so a heavy dependency such as libsumo is imported
only by the run that uses it). An unknown name fails with the valid names
and the closest one, compared case-insensitively (``difflib``, as
Gymnasium's registry does).

Third-party packages add entries through the entry-point group
``v2i.plugins``; every such plug-in is loaded once, the first time any
registry is asked for a name or its list of names, so the CLI, the sweep
checks and ``Simulation`` all see the same entries. A plug-in is a function
``register(registries)``; ``registries.<axis>`` is the registry of that
axis (``traffic``, ``comm``, ``controllers``, ``sources``, ``scenarios``,
``validation``, ``protocols``), and ``registries.traffic["name"] = Factory``
or ``registries.traffic.register("name", Factory)`` adds an entry.

This module imports nothing else of v2i, so any module may import it
without an import circle; the modules that define the registries are named
in :data:`HOMES` and imported by name only when a plug-in asks for a
registry that is not yet defined.
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Iterator
from importlib import metadata
from typing import Any, Generic, TypeVar

T = TypeVar("T")

#: Entry-point group of the plug-ins.
GROUP = "v2i.plugins"

#: The axes a plug-in may extend, and the module that defines each registry.
HOMES: dict[str, str] = {
    "traffic": "v2i.traffic",
    "comm": "v2i.comm",
    "controllers": "v2i.control",
    "sources": "v2i.control.sources",
    "scenarios": "v2i.scenarios",
    "validation": "v2i.radio_validation",
    "protocols": "v2i.protocols",
}

_REGISTRIES: dict[str, Registry] = {}
_plugins_loaded = False


class RegistryError(Exception):
    """Base class of the registry's own errors."""


class UnknownName(RegistryError, LookupError):
    """A name is not registered (the message lists the valid ones and the closest)."""


class PluginError(RegistryError, ImportError):
    """A ``v2i.plugins`` entry point failed to load (the message names it)."""


class DuplicateName(RegistryError, ValueError):
    """Two different objects were registered under one name."""


class _Lazy:
    """An entry given as ``"module:attribute"``, imported on first lookup."""

    __slots__ = ("target",)

    def __init__(self, target: str) -> None:
        module, sep, attr = target.partition(":")
        if not sep or not module or not attr:
            raise ValueError(f"a lazy entry is 'module:attribute', got {target!r}")
        self.target = target

    def load(self) -> Any:
        module, _, attr = self.target.partition(":")
        obj: Any = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
        return obj

    def __repr__(self) -> str:
        return f"<lazy {self.target}>"


class Registry(Generic[T]):
    """Names -> objects of one kind, with suggestions and plug-ins.

    Parameters
    ----------
    kind : str
        What a name designates, for messages (``"traffic backend"``).
    axis : str, optional
        Name under which plug-ins see this registry (``registries.traffic``);
        None keeps it private (no plug-in can extend it).
    error : type, optional
        Exception class raised for an unknown name (a subclass of
        :class:`UnknownName`; v2i passes its ``UnknownBackend``).
    plugins : bool
        Load the ``v2i.plugins`` entry points before the first lookup.

    Examples
    --------
    >>> r = Registry("colour", plugins=False)
    >>> _ = r.register("red", 0xFF0000)
    >>> _ = r.register("hsv", lazy="colorsys:rgb_to_hsv")
    >>> r.get("red")
    16711680
    >>> r.suggest("Red")
    'red'
    """

    def __init__(
        self, kind: str, *, axis: str | None = None, error: type[Exception] = UnknownName, plugins: bool = True
    ) -> None:
        self.kind = kind
        self.axis = axis
        self.error = error
        self.plugins = plugins
        self._entries: dict[str, Any] = {}
        self._help: dict[str, str] = {}
        if axis is not None:
            _REGISTRIES[axis] = self

    # -- registration -------------------------------------------------------
    def register(
        self, name: str, obj: Any = None, *, lazy: str | None = None, help: str = "", replace: bool = False
    ) -> Any:
        """Register ``obj`` (or ``lazy="module:attribute"``) as ``name``.

        Without ``obj`` nor ``lazy`` it returns a decorator. Registering the
        same object twice is harmless; another object under a taken name
        raises :class:`DuplicateName` unless ``replace`` is true.
        """
        if not isinstance(name, str) or not name:
            raise TypeError(f"a {self.kind} name must be a non-empty string, got {name!r}")
        if obj is None and lazy is None:

            def decorator(target: Any) -> Any:
                self.register(name, target, help=help, replace=replace)
                return target

            return decorator
        if obj is not None and lazy is not None:
            raise TypeError("give either an object or lazy='module:attribute', not both")
        entry = _Lazy(lazy) if lazy is not None else obj
        old = self._entries.get(name)
        if old is not None and not replace and not _same(old, entry):
            raise DuplicateName(f"{self.kind} {name!r} is already registered ({old!r})")
        self._entries[name] = entry
        if help or name not in self._help:
            self._help[name] = help or _first_line(obj)
        return obj

    def __setitem__(self, name: str, obj: Any) -> None:
        self.register(name, obj, replace=True)

    def pop(self, name: str, default: Any = None) -> Any:
        """Remove ``name`` (tests and plug-in unloading); return its entry or ``default``."""
        self._help.pop(name, None)
        return self._entries.pop(name, default)

    # -- lookup -------------------------------------------------------------
    def _ensure_plugins(self) -> None:
        if self.plugins:
            load_plugins()

    def get(self, name: str) -> T:
        """The object registered as ``name`` (imported now if it was lazy).

        Raises
        ------
        UnknownName
            (or the registry's ``error`` class) listing the valid names and the
            closest one.
        """
        self._ensure_plugins()
        if not isinstance(name, str):
            raise self.error(
                f"{self.kind} must be given by name (a string), got {name!r} (valid: {', '.join(self._entries)})"
            )
        try:
            entry = self._entries[name]
        except KeyError:
            raise self.unknown(name) from None
        if isinstance(entry, _Lazy):
            entry = self._entries[name] = entry.load()
        return entry

    __getitem__ = get

    def __contains__(self, name: object) -> bool:
        self._ensure_plugins()
        return name in self._entries

    def names(self) -> tuple[str, ...]:
        """Registered names, in registration order."""
        self._ensure_plugins()
        return tuple(self._entries)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def items(self) -> list[tuple[str, T]]:
        """(name, object) pairs; imports every lazy entry."""
        return [(n, self.get(n)) for n in self.names()]

    def values(self) -> list[T]:
        """Registered objects, in registration order (lazy ones imported now)."""
        return [obj for _, obj in self.items()]

    def help(self, name: str) -> str:
        """One line describing ``name`` (given at registration, else the object's docstring)."""
        self._ensure_plugins()
        return self._help.get(name, "")

    # -- errors -------------------------------------------------------------
    def suggest(self, name: str) -> str | None:
        """The registered name closest to ``name``, case-insensitively, or None."""
        if not isinstance(name, str):
            return None
        names = list(self._entries)
        low = {n.lower(): n for n in names}
        if name.lower() in low:
            return low[name.lower()]
        close = difflib.get_close_matches(name.lower(), list(low), n=1)
        return low[close[0]] if close else None

    def unknown(self, name: str) -> Exception:
        """The exception for an unknown ``name``: the valid names and the closest one."""
        close = self.suggest(name)
        hint = f"; did you mean {close!r}?" if close else ""
        return self.error(f"unknown {self.kind} {name!r} (valid: {', '.join(self._entries)}){hint}")

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {', '.join(self._entries)})"


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, _Lazy) and isinstance(b, _Lazy):
        return a.target == b.target
    return a is b


def _first_line(obj: Any) -> str:
    doc = getattr(obj, "__doc__", None) if obj is not None and not isinstance(obj, (str, int, float)) else None
    return doc.strip().splitlines()[0] if doc and doc.strip() else ""


class Registries:
    """What a plug-in's ``register`` function receives: ``registries.<axis>``."""

    def __getattr__(self, axis: str) -> Registry:
        if axis.startswith("_"):
            raise AttributeError(axis)
        if axis not in _REGISTRIES and axis in HOMES:
            importlib.import_module(HOMES[axis])
        try:
            return _REGISTRIES[axis]
        except KeyError:
            raise AttributeError(f"no registry {axis!r} (registries: {', '.join(HOMES)})") from None

    def __repr__(self) -> str:
        return f"Registries({', '.join(HOMES)})"


def registry(axis: str) -> Registry:
    """The registry of ``axis`` (imports the module that defines it if needed)."""
    return getattr(Registries(), axis)


def load_plugins(force: bool = False) -> list[str]:
    """Load every ``v2i.plugins`` entry point (once per process); return their names.

    Parameters
    ----------
    force : bool
        Load them again (their modules are imported once; ``register`` runs again).

    Raises
    ------
    PluginError
        A plug-in failed to import or to register (its name and target given).
    """
    global _plugins_loaded
    if _plugins_loaded and not force:
        return []
    _plugins_loaded = True  # before running them: a plug-in's own lookups must not recurse
    names = []
    regs = Registries()
    for ep in metadata.entry_points(group=GROUP):
        try:
            ep.load()(regs)
        except Exception as e:
            raise PluginError(f"plug-in {ep.name!r} ({ep.value}) failed to load: {type(e).__name__}: {e}") from e
        names.append(ep.name)
    return names


__all__ = [
    "DuplicateName",
    "GROUP",
    "HOMES",
    "PluginError",
    "Registries",
    "Registry",
    "RegistryError",
    "UnknownName",
    "load_plugins",
    "registry",
]
