"""Equilibria of a spec with unilateral rows: one search per active set.

A resting contact (g = 0 with a compressive force) is an equilibrium of the system with
that row held as a bilateral constraint; a point with every g > 0 is one of the free
system. So for every subset S of the rows (the active set; at most MAX_ROWS rows, 2^k
subsets) the equilibria of the spec with g_S = 0 added to its holonomic constraints are
found and classified as any spec's (:func:`cdyn.engine.analysis.classify.analyze`); a set
is kept only when, at its point (continua are left out, with a note: the gaps are
checked at points),

- every row outside S has g > GAP_TOL (a point with g = 0 there belongs to a larger S),
- no gap is below zero, and
- the contact forces at rest of the rows of S, from Gauss's principle with the rows as
  inequalities (:mod:`cdyn.engine.integrate.lcp`), are all > 0: it pushes, so the
  contact holds (a row that would pull is no contact: the point is dropped).

Each kept set names its active rows (``active``: their names, empty for a free one). The
verdict is that of the motion with the active rows held: a perturbation that lifts a row
off is outside the linearisation.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import sympy as sp

#: Largest number of unilateral rows whose 2^k active sets are searched.
MAX_ROWS = 6
#: A gap above this is free; within it of zero, at contact.
GAP_TOL = 1e-9
#: A contact force at rest must exceed this (relative to the weight scale |Q|) to hold.
FORCE_RTOL = 1e-9


def contact_equilibria(spec, verify, analyze) -> tuple[dict, list[str]]:
    """The equilibria document of ``spec`` with its unilateral rows (see the module).

    Parameters
    ----------
    spec : Spec
        With ``spec.unilateral`` rows.
    verify : VerifyOptions or None
    analyze : callable
        ``analyze(spec, verify) -> (doc, notes)`` for a spec without unilateral rows.
    """
    from cdyn.engine.integrate.lcp import gauss_with_inequalities
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.lambdified import LambdifiedModel, compile_numpy

    rows = spec.unilateral
    k = len(rows)
    base = dataclasses.replace(spec, unilateral=())
    model = LambdifiedModel(ConstrainedSystem(base))
    subs = spec.parameter_substitution()
    gaps = [sp.sympify(r.gap).xreplace(subs) for r in rows]
    gap_fn = compile_numpy((list(spec.q),), gaps)
    G_fn = compile_numpy((list(spec.q),), [sp.diff(g, x) for g in gaps for x in spec.q])
    subsets = [()] + [S for size in range(1, k + 1)
                      for S in itertools.combinations(range(k), size)] if k <= MAX_ROWS \
        else [()] + [(i,) for i in range(k)]
    doc, notes, sets, unchecked = None, [], [], 0
    n = model.n
    for S in subsets:
        names = tuple(r.name for i, r in enumerate(rows) if i in S)
        sub = dataclasses.replace(
            base, holonomic=tuple(base.holonomic) + tuple(gaps[i] for i in S),
            holonomic_names=tuple(base.constraint_names()[0]) + names)
        doc_S, notes_S = analyze(sub, verify)
        if doc is None:
            doc = doc_S
        for note in notes_S:
            if note not in notes:
                notes.append(note)
        for entry in doc_S["sets"]:
            point = _base_point(entry, spec)
            if point is None:
                unchecked += 1
                continue
            q = np.array([point[c] for c in spec.coordinates], dtype=float)
            g = np.array(gap_fn(q), dtype=float).reshape(k)
            free = [i for i in range(k) if i not in S]
            if np.any(g < -GAP_TOL) or any(g[i] <= GAP_TOL for i in free):
                continue
            if S:
                M, Q, A, b = (np.asarray(x, dtype=float) for x in model.dynamics(
                    0.0, q, np.zeros(n), model.p))
                M, Q = M.reshape(n, n), Q.reshape(n)
                A, b = A.reshape(model.m, n), b.reshape(model.m)
                G = np.array(G_fn(q), dtype=float).reshape(k, n)[list(S)]
                sol = gauss_with_inequalities(M, np.linalg.solve(M, Q), A, b, G,
                                              np.zeros(len(S)))
                if np.any(sol.lam <= FORCE_RTOL * max(1.0, float(np.abs(Q).max()))):
                    continue
                entry["contact_force"] = {name: float(f) for name, f in
                                          zip(names, sol.lam, strict=True)}
            entry["active"] = list(names)
            sets.append(entry)
    doc = dict(doc)
    doc["sets"] = sets
    doc["unilateral"] = [r.name for r in rows]
    if unchecked:
        notes.append(f"{unchecked} continuum set(s) left out: their gaps and contact forces "
                     "are checked at points only")
    if k > MAX_ROWS:
        notes.append(f"{k} unilateral rows: only the free set and each row alone were "
                     f"searched (at most {MAX_ROWS} rows get every active set)")
    notes.append("unilateral rows: each set names its active rows (held at g = 0 with a "
                 "compressive force); its verdict is that of the motion with them held")
    doc["notes"] = list(notes)
    return doc, notes


def _base_point(entry: dict, spec) -> dict | None:
    """The set's point, or None for a continuum (not checked against the gaps here)."""
    return entry.get("point")
