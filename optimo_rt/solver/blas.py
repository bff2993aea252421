"""One BLAS thread for the solver's linear algebra.

The matrices here are small (the Gauss-Newton model is n x n, n < 1,000; a node block's Jacobian) and
the solver shares the cores with the editor's frame loop. OpenBLAS's own threads then spin against
each other: J^T J of the stick figure's model took 34 ms with 2 threads on a loaded 2-core machine and
4 ms with one. ``optimo_rt/__init__.py`` sets the environment for fresh processes; this also covers a
process that loaded numpy before optimo-rt.
"""

from __future__ import annotations

_done = False


def limit_blas_threads() -> None:
    """Limit BLAS to one thread in this process (once; the user's OPENBLAS_NUM_THREADS etc. above 1
    are respected)."""
    global _done
    if _done:
        return
    _done = True
    import os

    asked = [os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")]
    if any(a not in (None, "", "1") for a in asked):
        return
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
