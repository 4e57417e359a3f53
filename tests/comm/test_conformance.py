"""Every registered comm backend passes the CommBackend conformance kit."""

import pytest

from v2i.comm import BACKENDS
from v2i.testing import ContractViolation, check_comm_backend


@pytest.mark.parametrize("name", sorted(BACKENDS))
def test_registered_backend_conforms(name):
    check_comm_backend(BACKENDS[name])


def test_the_kit_catches_a_broken_backend():
    from v2i.comm import IdealComm

    class Duplicating(IdealComm):
        def advance(self, until):
            d = super().advance(until)
            import numpy as np

            from v2i.comm import Delivered

            return Delivered(np.concatenate([d.messages, d.messages]), d.events)

    with pytest.raises(ContractViolation):
        check_comm_backend(Duplicating)


def test_the_kit_catches_a_backend_that_ignores_send_times():
    from v2i.comm import IdealComm

    class Eager(IdealComm):
        """Hands every row over at the call's time, whatever its ``sent``."""

        def _defer(self, op, msgs, t):
            self._catch_up(t)
            return msgs

    with pytest.raises(ContractViolation, match="recv >= sent|handed over"):
        check_comm_backend(Eager)
