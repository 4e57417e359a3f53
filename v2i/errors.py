"""The one error hierarchy of v2i.

Every error raised on purpose by the SDK derives from :class:`V2IError`, so a
caller can catch the SDK's own failures without swallowing programming errors.
Input errors also derive from the matching built-in (``ValueError``,
``LookupError``, ``ImportError``) so generic handlers keep working.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class V2IError(Exception):
    """Base class of every error the SDK raises on purpose."""


class ConfigError(V2IError, ValueError):
    """A parameter, scenario or file has a value that breaks a rule.

    The message names the parameter (or file, or item), the value and the rule.
    """


class UnknownBackend(V2IError, LookupError):
    """A registry name (traffic backend, comm backend, controller...) is unknown."""


class BackendUnavailable(V2IError, ImportError):
    """A backend's optional dependency is missing; the message says what to install."""


class IncompatibleBackends(V2IError):
    """Two parts of a simulation cannot work together; the message names both."""


class SimulationError(V2IError, RuntimeError):
    """A backend failed while a run was in progress (the message gives the time)."""


def unknown_name(kind: str, name: str, valid: Iterable[str]) -> UnknownBackend:
    """Build an :class:`UnknownBackend` listing valid names and the closest one.

    Parameters
    ----------
    kind
        What the name designates, e.g. ``"traffic backend"``.
    name
        The name that was asked for.
    valid
        The registered names.
    """
    valid = sorted(valid)
    close = difflib.get_close_matches(name, valid, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return UnknownBackend(f"unknown {kind} {name!r} (valid: {', '.join(valid)}){hint}")
