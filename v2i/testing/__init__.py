"""Test helpers for backend authors: conformance kits and in-memory fakes.

``check_traffic_backend(backend_factory, scenario)`` runs the TrafficBackend
contract on a backend (see :mod:`v2i.testing.traffic`).
"""

from .comm import check_comm_backend
from .invariants import bad_indicators, conflicting_greens
from .traffic import ContractViolation, check_traffic_backend

__all__ = ["ContractViolation", "bad_indicators", "check_comm_backend", "check_traffic_backend", "conflicting_greens"]
