"""Test-session setup.

cdyn.engine makes BLAS single-threaded when it is imported before numpy (see its
__init__); test modules import numpy first, so the same defaults are set here, before any
test module is collected. Subprocesses (`cdyn run ...`) inherit them.
"""

import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")
