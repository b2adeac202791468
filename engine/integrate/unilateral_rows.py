"""The unilateral rows of a spec as numbers: g(q, t), G = dg/dq, g_t, the rest of the gap
acceleration and the restitution, lambdified with a run's parameters (the terms are
:mod:`cdyn.engine.model.unilateral`'s); and the refusal of a start with g < 0.

What a run does with them is :mod:`cdyn.engine.integrate.contact`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class UnilateralRows:
    """The k rows as numbers.

    Attributes
    ----------
    names, fields : tuple of str, length k
        The rows' names and their spec fields (``constraints.unilateral[K]``).
    lines : tuple of (int or None)
    restitution : ndarray (k,)
    gap : callable ``(t, q) -> (k,)``
    jacobian : callable ``(t, q) -> (G (k, n), g_t (k,))``
    rest : callable ``(t, q, q_dot) -> (k,)``: g_ddot - G q_ddot.
    """

    names: tuple
    fields: tuple
    lines: tuple
    restitution: np.ndarray
    gap: object
    jacobian: object
    rest: object


def unilateral_rows(spec, parameter_names: tuple[str, ...], p: np.ndarray
                    ) -> UnilateralRows | None:
    """The :class:`UnilateralRows` of ``spec.unilateral`` (None without), lambdified with
    the parameters bound to ``p``."""
    rows = spec.unilateral
    if not rows:
        return None
    from cdyn.engine.model.unilateral import unilateral_terms
    from cdyn.engine.numeric.lambdified import compile_numpy

    terms = unilateral_terms(spec)
    params = [spec.parameters[k] for k in parameter_names]
    q, q_dot, t = list(spec.q), list(spec.q_dot), spec.t
    k, n = len(rows), len(q)
    p = np.array(p, dtype=float)
    gap_fn = compile_numpy((t, q, params), terms.gap)
    jac_fn = compile_numpy((t, q, params), list(terms.G) + terms.g_t)
    rest_fn = compile_numpy((t, q, q_dot, params), terms.rest)
    e_fn = compile_numpy((params,), terms.restitution)

    def vector(values, size):
        return np.array([float(v) for v in np.broadcast_to(
            np.asarray(values, dtype=object).ravel(), (size,))], dtype=float) \
            if size else np.zeros(0)

    def jacobian(tt, qq):
        values = vector(jac_fn(tt, qq, p), k * n + k)
        return values[:k * n].reshape(k, n), values[k * n:]

    fields = tuple(r.field or f"constraints.unilateral[{i}]" for i, r in enumerate(rows))
    return UnilateralRows(
        tuple(r.name for r in rows), fields, tuple(r.line for r in rows),
        vector(e_fn(p), k), lambda tt, qq: vector(gap_fn(tt, qq, p), k), jacobian,
        lambda tt, qq, vv: vector(rest_fn(tt, qq, vv, p), k))


def refuse_penetrating_start(spec, rows: UnilateralRows, t0: float, q0: np.ndarray) -> None:
    """Refuse (SpecError, exit 2) an initial state with a gap below zero: a row that
    starts penetrated has no impact law (its field, line and value are named)."""
    from cdyn.engine.errors import Problem, SpecError

    g = rows.gap(t0, np.asarray(q0, dtype=float))
    # rounding of the consistent initial state: a gap of a few ulps of its scale is 0
    tol = 64 * np.finfo(float).eps * np.maximum(1.0, np.abs(np.asarray(q0)).max(initial=1.0))
    bad = [i for i in range(len(g)) if not g[i] >= -tol]
    if bad:
        raise SpecError(spec.source, [Problem(
            rows.fields[i], f"the unilateral row '{rows.names[i]}' starts penetrated: "
            f"g = {g[i]:.10g} < 0 at t = {t0:g} (a gap must be >= 0 at the start)",
            rows.lines[i]) for i in bad])
