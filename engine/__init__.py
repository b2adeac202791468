"""cdyn engine: spec language, symbolic model and numerics of constrained motion.

Heavy modules (sympy, scipy, h5py) are imported by the submodules that need them, never
here, so that ``cdyn --help`` starts fast.
"""

__version__ = "0.1.0"
