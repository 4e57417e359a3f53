"""One BLAS thread for numpy where its sums would otherwise depend on the thread count.

``np.dot`` of two float64 vectors is computed by numpy's BLAS (OpenBLAS in the
PyPI wheels). OpenBLAS splits a product of more than 10,000 elements over its
threads and adds the partial sums, so the last bits of the result depend on how
many threads it runs: on a two-core machine one thread and two give different
sums for vectors of 20,000 elements and more (docs/reproducibility.md, "BLAS
threads"). The thread count is a property of the machine and of the executor
(Dask's nanny starts its workers with one BLAS thread), so a run whose model
takes such a product would depend on where it runs. :func:`one_thread` runs the
products of a block on one BLAS thread: the sums of a one-core machine,
wherever the run is. Split products are also slower than one thread at these
sizes (waking the threads costs more than the sum).
"""

from __future__ import annotations

import contextlib

#: Elements from which a BLAS may split a product over its threads (OpenBLAS: above 10,000); below
#: this, :func:`one_thread` does nothing.
SPLIT = 4096

_CONTROLLER: list = []


def one_thread(n: int) -> contextlib.AbstractContextManager:
    """A context in which numpy's BLAS runs one thread, for products of ``n`` elements.

    Parameters
    ----------
    n : int
        The length of the vectors the block multiplies. Below :data:`SPLIT`
        the context does nothing (about 10 us saved per use).

    Notes
    -----
    The limit is set through threadpoolctl, for the process, and the
    previous thread count is restored when the block ends.
    """
    if n < SPLIT:
        return contextlib.nullcontext()
    if not _CONTROLLER:
        from threadpoolctl import ThreadpoolController  # imported here: `import v2i` stays light

        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api="blas")
