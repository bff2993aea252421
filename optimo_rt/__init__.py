"""optimo-rt: optimization-guided editing of keyframed character motion.

The optimizer changes only tangent handles (angle and the two handle lengths of each key);
keys never move.
"""

import os

# One BLAS thread unless the user says otherwise (set before numpy loads OpenBLAS). The matrices here are
# small (the Gauss-Newton model is n x n, n < 1,000) and the solver shares the cores with the editor's
# frame loop: OpenBLAS's threads then spin against each other, J^T J of the stick figure took 34 ms with
# 2 threads on a loaded 2-core machine and 4 ms with 1 (benchmarks/convergence.py runs under this).
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

__version__ = "0.1.0"
