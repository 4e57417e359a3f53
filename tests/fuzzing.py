"""Settings shared by the fuzz tests (tests/test_fuzz_*.py).

CI runs a few examples per test, derandomized (the same cases every time),
with no deadline (a run's wall time depends on the machine's load). A local
campaign runs many more: ``V2I_FUZZ_EXAMPLES=200 uv run pytest tests/test_fuzz_*.py``
(each test then draws that many examples; ``V2I_FUZZ_RANDOM=1`` also draws
new cases each time instead of the fixed sequence). docs/faults.md, "Fuzzing".
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

#: Examples per test in a local campaign (0: the CI's own small numbers).
EXAMPLES = int(os.environ.get("V2I_FUZZ_EXAMPLES", "0") or 0)
RANDOM = os.environ.get("V2I_FUZZ_RANDOM", "") not in ("", "0")


def fuzz(ci_examples: int) -> settings:
    """Hypothesis settings: ``ci_examples`` examples in CI, ``V2I_FUZZ_EXAMPLES`` in a local campaign."""
    return settings(
        max_examples=EXAMPLES or ci_examples,
        deadline=None,
        derandomize=not RANDOM,
        database=None,
        suppress_health_check=[
            HealthCheck.too_slow,
            HealthCheck.data_too_large,
            HealthCheck.filter_too_much,
            HealthCheck.function_scoped_fixture,  # the fixtures (patches, a scratch folder) hold for every example
        ],
        print_blob=True,
    )
