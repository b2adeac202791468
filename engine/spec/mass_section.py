"""The `mass` section of a spec: the mass matrix M(q, t) and its checks.

``identity`` (the default), n diagonal entries or an n-by-n list of lists; entries are
expressions of the coordinates, parameters and t (never velocities). A full matrix must be
symmetric, and a matrix that is constant at the parameter values must be finite and
positive definite.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from cdyn.engine.spec.reader import SpecReader
from cdyn.engine.spec.yaml_source import Node


def read_mass(reader: SpecReader, names: dict[str, sp.Basic], velocities: set[sp.Symbol],
              n: int, substitution: dict[sp.Symbol, sp.Expr]) -> tuple[sp.Matrix | None, str]:
    """`mass`: ``identity`` (the default), n diagonal entries or an n-by-n list of lists.

    A full matrix must be symmetric; a matrix that is constant at the parameter values
    (``substitution``) must be finite and positive definite.

    Returns
    -------
    mass : sympy.Matrix, shape (n, n), or None when refused
    kind : str
        "identity", "diagonal", "full" or "invalid".
    """
    node = reader.section("mass")
    if node is None:
        return sp.eye(n), "identity"
    if node.kind == "scalar" and node.text.strip() == "identity":
        return sp.eye(n), "identity"
    if node.kind != "seq":
        reader.fail("mass", "must be 'identity', a list of n diagonal entries, or an n-by-n "
                    "list of lists", node)
        return None, "invalid"
    rows = node.items
    if rows and all(r.kind == "seq" for r in rows):
        kind = "full"
        if len(rows) != n or any(len(r.items) != n for r in rows):
            shape = f"{len(rows)} rows of lengths {[len(r.items) for r in rows]}"
            reader.fail("mass", f"full mass matrix must be {n}x{n} (got {shape})", node)
            return None, "invalid"
        entries = [(i, j, f"mass[{i}][{j}]", c)
                   for i, r in enumerate(rows) for j, c in enumerate(r.items)]
    elif all(r.kind == "scalar" for r in rows):
        kind = "diagonal"
        if len(rows) != n:
            reader.fail("mass", f"diagonal mass needs {n} entries (one per coordinate), got "
                        f"{len(rows)}", node)
            return None, "invalid"
        entries = [(i, i, f"mass[{i}]", c) for i, c in enumerate(rows)]
    else:
        reader.fail("mass", "mix of numbers and rows: give a list of n entries or n rows",
                    node)
        return None, "invalid"
    M = sp.zeros(n, n)
    ok = True
    for i, j, path, child in entries:
        value = reader.expression(child, path, names)
        if value is None or not reader.no_velocities(value, velocities, path, child,
                                                     "the mass matrix"):
            ok = False
            continue
        M[i, j] = value
    if ok and kind == "full":
        ok = _symmetric(reader, M, node)
    if not ok or not _positive_definite(reader, M.subs(substitution), node):
        return None, "invalid"
    return M, kind


def _symmetric(reader: SpecReader, M: sp.Matrix, node: Node) -> bool:
    """Whether the full mass matrix ``M`` is symmetric; records each asymmetric pair."""
    ok = True
    n = M.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            if sp.simplify(M[i, j] - M[j, i]) != 0:
                reader.fail("mass", f"mass matrix is not symmetric: entry [{i}][{j}] "
                            f"= {M[i, j]} but [{j}][{i}] = {M[j, i]}", node)
                ok = False
    return ok


def _positive_definite(reader: SpecReader, numeric: sp.Matrix, node: Node) -> bool:
    """Whether a mass matrix at the parameter values is finite and positive definite.

    Only a constant matrix can be checked before a run; one that still depends on q or t
    passes here."""
    if numeric.free_symbols:
        return True
    n = numeric.shape[0]
    try:
        values = np.array(numeric.evalf(), dtype=float)
    except (OverflowError, TypeError, ValueError):
        values = np.full((n, n), np.nan)
    if not np.isfinite(values).all():  # an entry such as 10**400 overflows a double
        reader.fail("mass", "mass matrix entries are not finite numbers at the "
                    "parameter values", node)
        return False
    eigs = np.linalg.eigvalsh((values + values.T) / 2)
    if eigs.size and eigs.min() <= 0:  # size 0: no coordinates (reported there)
        reader.fail("mass", f"mass matrix is not positive definite (smallest eigenvalue "
                    f"{eigs.min():.6g})", node)
        return False
    return True
