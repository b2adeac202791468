"""Whether a mass matrix M can be trusted, and which coordinates make it singular.

One test serves the initial state (:mod:`.initial`), every evaluation of the Python
backend (:mod:`.dynamics`) and the C code (``compiled/csrc/uk_dop853.c`` repeats it with
the same constant): M is usable when it is finite, its Cholesky factorization M = L L^T
succeeds, and (min_i L_ii / max_i L_ii)^2, an estimate of 1/cond(M) that costs nothing
once L is known, is at least :data:`MASS_MIN_RECIPROCAL_CONDITION`. Only when the test
fails is the eigen-decomposition computed that says how ill-conditioned M is and along
which coordinates it degenerates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: M is numerically singular when (min pivot / max pivot)^2, about 1/cond(M), is below this:
#: the accelerations M^-1 Q then carry relative rounding errors cond(M) * eps > 2e-6, and
#: no step-size control can meet a tolerance near them. Measured on M = diag(2 - t, 1) with
#: a constant force (DOP853, rtol 1e-10): the run reaches 1/cond = 1e-10 after about 110
#: steps and then, with the former limit 1e-12, spent 3000 more steps (12 s) before its
#: step size collapsed at 2 - t = 9e-12 without saying why.
MASS_MIN_RECIPROCAL_CONDITION = 1e-10
#: A coordinate is named as taking part in M's (near-)null directions when its component
#: in the unit eigenvectors of those directions is at least this large (in norm).
NULL_DIRECTION_SHARE = 0.2

#: The kinds of :class:`MassSingularity`.
NOT_FINITE, NOT_POSITIVE_DEFINITE, SINGULAR = "not_finite", "not_positive_definite", "singular"


@dataclass(frozen=True)
class MassSingularity:
    """Why M cannot be used at a state.

    Attributes
    ----------
    kind : {"not_finite", "not_positive_definite", "singular"}
    smallest_eigenvalue : float
        Of the symmetric part (nan when M is not finite).
    reciprocal_condition : float
        lambda_min / lambda_max of the symmetric part (nan when M is not finite).
    coordinates : tuple of str
        The coordinates M degenerates along: the rows that vanish, or that become
        dependent (the support of the eigenvectors of its small eigenvalues).
    """

    kind: str
    smallest_eigenvalue: float
    reciprocal_condition: float
    coordinates: tuple[str, ...]

    def reason(self, where: str = "") -> str:
        """The clause after "mass matrix": what is wrong, ``where`` (e.g. " at t=1"), and
        along which coordinates."""
        if self.kind == NOT_FINITE:
            return f"is not finite{where}"
        if self.kind == NOT_POSITIVE_DEFINITE and self.smallest_eigenvalue < 0:
            # A negative eigenvalue: M is indefinite along these coordinates, its rows
            # need not vanish (T = (x_dot**2 - y_dot**2)/2 was said to have a vanishing row).
            along = f"; negative along {', '.join(self.coordinates)}" if self.coordinates \
                else ""
        else:
            along = _along(self.coordinates)
        if self.kind == NOT_POSITIVE_DEFINITE:
            return (f"is not positive definite{where} (smallest eigenvalue "
                    f"{self.smallest_eigenvalue:.3e}{along})")
        cond = 1.0 / self.reciprocal_condition if self.reciprocal_condition > 0 else np.inf
        return (f"is numerically singular{where} (cond(M) = {cond:.3e}, 1/cond below "
                f"{MASS_MIN_RECIPROCAL_CONDITION:g}{along}): no acceleration is determined "
                "there (e.g. a coordinate singularity, or a mass that vanishes)")


def _along(coordinates: tuple[str, ...]) -> str:
    if not coordinates:
        return ""
    if len(coordinates) == 1:
        return f"; the row of {coordinates[0]} vanishes"
    return f"; the rows of {', '.join(coordinates)} vanish or become dependent"


def pivot_reciprocal_condition(L: np.ndarray) -> float:
    """(min_i L_ii / max_i L_ii)^2 of a Cholesky factor L (n, n): about 1/cond(M)."""
    d = np.abs(np.diag(L))
    return float((d.min() / d.max()) ** 2) if d.size and d.max() > 0 else 0.0


def mass_singularity(M: np.ndarray, names: list[str] | tuple[str, ...]
                     ) -> MassSingularity | None:
    """The test of the module docstring: None when M (n, n) is usable, else why not."""
    M = np.asarray(M, dtype=float)
    if not np.all(np.isfinite(M)):
        return MassSingularity(NOT_FINITE, np.nan, np.nan, ())
    try:
        L = np.linalg.cholesky((M + M.T) / 2)
    except np.linalg.LinAlgError:
        return describe(M, names, NOT_POSITIVE_DEFINITE)
    if pivot_reciprocal_condition(L) < MASS_MIN_RECIPROCAL_CONDITION:
        return describe(M, names, SINGULAR)
    return None


def describe(M: np.ndarray, names: list[str] | tuple[str, ...], kind: str) -> MassSingularity:
    """The :class:`MassSingularity` of a finite M (n, n) that failed the test as ``kind``."""
    S = (np.asarray(M, dtype=float) + np.asarray(M, dtype=float).T) / 2
    w, V = np.linalg.eigh(S)
    top = max(float(np.abs(w).max(initial=0.0)), np.finfo(float).tiny)
    small = w <= MASS_MIN_RECIPROCAL_CONDITION * top
    if not small.any():  # the pivot estimate flagged it; take the smallest direction
        small = w == w.min()
    share = np.sqrt((V[:, small] ** 2).sum(axis=1))
    picked = tuple(names[i] for i in np.flatnonzero(share >= NULL_DIRECTION_SHARE))
    rcond = float(w.min() / top) if w.max() > 0 else 0.0
    return MassSingularity(kind, float(w.min()), rcond, picked)
