"""attrs validators that raise :class:`~v2i.errors.ConfigError`.

Each message names the parameter, the value and the rule, e.g.
``min_state_duration must be > 0, got -1.0``. attrs' own validators raise
``TypeError``/``ValueError`` with less helpful text, hence these.
"""

from __future__ import annotations

import math
from typing import Any

from .errors import ConfigError


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            import numpy as np

            if isinstance(value, np.number) and not isinstance(value, np.bool_):
                return float(value)
        except ImportError:  # pragma: no cover - numpy is a core dependency
            pass
        raise ConfigError(f"{name} must be a number, got {value!r}")
    if math.isnan(value):
        raise ConfigError(f"{name} must be a number, got nan")
    return float(value)


def positive(inst: Any, attr: Any, value: Any) -> None:
    """Finite and strictly greater than zero."""
    v = _number(attr.name, value)
    if not (v > 0 and math.isfinite(v)):
        raise ConfigError(f"{attr.name} must be > 0 and finite, got {value!r}")


def non_negative(inst: Any, attr: Any, value: Any) -> None:
    """Finite and at least zero."""
    v = _number(attr.name, value)
    if not (v >= 0 and math.isfinite(v)):
        raise ConfigError(f"{attr.name} must be >= 0 and finite, got {value!r}")


def probability(inst: Any, attr: Any, value: Any) -> None:
    """Within [0, 1]."""
    v = _number(attr.name, value)
    if not 0.0 <= v <= 1.0:
        raise ConfigError(f"{attr.name} must be within [0, 1], got {value!r}")


def finite(inst: Any, attr: Any, value: Any) -> None:
    """Any finite number."""
    v = _number(attr.name, value)
    if not math.isfinite(v):
        raise ConfigError(f"{attr.name} must be finite, got {value!r}")


def greater_than(bound: float):
    """Strictly greater than ``bound`` and finite."""

    def check(inst: Any, attr: Any, value: Any) -> None:
        v = _number(attr.name, value)
        if not (v > bound and math.isfinite(v)):
            raise ConfigError(f"{attr.name} must be > {bound:g} and finite, got {value!r}")

    return check


def positive_or_inf(inst: Any, attr: Any, value: Any) -> None:
    """Strictly positive; ``inf`` allowed (meaning: no limit)."""
    v = _number(attr.name, value)
    if not v > 0:
        raise ConfigError(f"{attr.name} must be > 0 (inf for no limit), got {value!r}")


def non_negative_int(inst: Any, attr: Any, value: Any) -> None:
    """An integer >= 0."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ConfigError(f"{attr.name} must be an integer >= 0, got {value!r}")


def positive_int(inst: Any, attr: Any, value: Any) -> None:
    """An integer >= 1."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{attr.name} must be an integer >= 1, got {value!r}")


def one_of(*choices: str):
    """One of the given strings."""

    def check(inst: Any, attr: Any, value: Any) -> None:
        if value not in choices:
            raise ConfigError(f"{attr.name} must be one of {', '.join(map(repr, choices))}, got {value!r}")

    return check


class _Named:
    """Stand-in for an attrs Attribute, so the validators can check plain arguments."""

    def __init__(self, name: str) -> None:
        self.name = name


def check(name: str, value: Any, rule) -> Any:
    """Apply validator ``rule`` to a plain argument ``name``; return the value."""
    rule(None, _Named(name), value)
    return value
