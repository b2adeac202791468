"""A sensitivity library with one run's sensitivities attached to its descriptor.

:func:`attach` gives the compiled driver a view of a sensitivity library
(:func:`cdyn.engine.compiled.build.build_sensitivities`) whose descriptor is the drivers'
copy made by ``cdyn_sens_attach`` (csrc/uk_sens.c): the targets' count k, dp/d(targets)
at the run's parameters and the scale sigma of S in the state. Every driver then
integrates y = [q, q_dot(, W), S / sigma] (ny = 2n + nw + 2nk) with S in the error norm,
its samples and dense output; the view frees the copy when it is dropped.
"""

from __future__ import annotations

import copy

import numpy as np

from cdyn.engine.compiled.constants import Unsupported
from cdyn.engine.compiled.library import CompiledLibrary, ptr


class _Attached:
    """The drivers' descriptor copy, freed with this object."""

    def __init__(self, lib, md: int):
        self.lib, self.md = lib, md

    def __del__(self):
        if self.md:
            self.lib.cdyn_sens_detach(self.md)
            self.md = None


def attach(library: CompiledLibrary, P: np.ndarray, sigma: float) -> CompiledLibrary:
    """A view of ``library`` whose descriptor carries the sensitivities of k targets.

    Parameters
    ----------
    library : CompiledLibrary
        A sensitivity library (``library.sens_model`` set).
    P : ndarray (np, k)
        dp/d(targets) at the run's parameters (a zero column for an initial value).
    sigma : float
        The state holds S / sigma (1: S in the error control).

    Raises
    ------
    Unsupported
        A plain library, or the drivers refused the copy (sizes, version, memory).
    """
    if library.sens_model is None:
        raise Unsupported("the library has no sensitivity derivatives")
    P = np.ascontiguousarray(P, dtype=float)
    k = P.shape[1]
    md = library.lib.cdyn_sens_attach(library.md, library.sens_model, int(k), ptr(P),
                                      float(sigma))
    if not md:
        raise Unsupported("the drivers could not attach the sensitivities to the model")
    view = copy.copy(library)
    view._attached = _Attached(library.lib, md)
    view.md = md
    view.n_sensitivities = k
    view.ny = library.ny + 2 * library.n * k
    return view
