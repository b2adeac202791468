"""cdyn engine: spec language, symbolic model and numerics of constrained motion.

Heavy modules (sympy, scipy, h5py) are imported by the submodules that need them, never
here, so that ``cdyn --help`` starts fast.
"""

import os as _os

__version__ = "0.1.0"

# Single-threaded BLAS/LAPACK unless the user chose otherwise. cdyn's dense linear algebra
# is small and per step (Cholesky of M, the m x m Gram solve), where a multi-threaded
# OpenBLAS only synchronizes: scipy's solve_triangular on a 4 x 4 factor took 93 us with 2
# threads against 11 us with 1 here, and 3 ms per call on a loaded 2-core machine (the car
# axis problem's RK45 run: 13 of its 16 s). Parallelism comes from processes (cdyn sweep).
# Must run before numpy is first imported, which no module of this package does earlier.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_variable, "1")
