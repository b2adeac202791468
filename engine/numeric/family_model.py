"""The numeric model of a templated family: each template evaluated over its index range.

:class:`FamilyModel` implements :class:`~cdyn.engine.numeric.interface.NumericModel` from
a :class:`~cdyn.engine.model.family_template.FamilyTemplate`: each template (a force, a
holonomic row, its Jacobian entries, phi_dot, b, an invariant) is one numpy function of
its members, generated once, and evaluated with numpy vectorised over i (the members'
values gathered from q and q_dot by index, a subscript outside 1..N wrapped (periodic) or
the boundary value, whose velocity is zero). Nothing here grows with N but the arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property

import numpy as np
import sympy as sp

from cdyn.engine.model.family_template import FamilyTemplate, Member
from cdyn.engine.numeric.interface import NumericModel
from cdyn.engine.numeric.lambdified import compile_numpy
from cdyn.engine.spec.float_values import float_values


class _SpecHolder:
    """What readers of ``model.system`` take from a templated model: the spec."""

    def __init__(self, spec):
        self.spec = spec


class FamilyModel(NumericModel):
    """A templated family's numeric model (see the module docstring).

    Parameters
    ----------
    spec : Spec
        The loaded spec (its coordinates, parameters and initial data).
    template : FamilyTemplate
    """

    has_term_derivatives = False
    term_derivatives = None
    has_energy = False

    def __init__(self, spec, template: FamilyTemplate):
        self.spec, self.template = spec, template
        self.system = _SpecHolder(spec)
        self.coordinates = tuple(spec.coordinates)
        self.parameter_names = tuple(spec.parameters)
        self.p = np.array(list(float_values(spec.parameter_values, self.parameter_names)
                               .values()))
        self.N = template.size_of(self.p)
        self.F = len(template.families)
        self.n = self.F * self.N
        self.h = sum(len(self.row_indices(r)) for r in template.rows)
        self.u, self.m = 0, self.h
        self.is_identity_mass = True
        self.invariant_names = tuple(name for name, _ in template.invariants)

    # --- gathering ------------------------------------------------------------------
    def row_indices(self, row) -> np.ndarray:
        T = self.template
        return np.arange(T.end(row.lo, self.N), T.end(row.hi, self.N) + 1)

    def _column(self, member: Member, i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(column of member at each i (0 where outside), inside mask)."""
        j = i + member.offset
        if self.template.periodic:
            j = (j - 1) % self.N + 1
        inside = (j >= 1) & (j <= self.N)
        return np.where(inside, (j - 1) * self.F + member.family, 0), inside

    def _values(self, member: Member, i, q, q_dot, p) -> np.ndarray:
        col, inside = self._column(member, i)
        source = q_dot if member.velocity else q
        out = np.where(inside, source[col], 0.0)
        if not member.velocity and not inside.all():
            j = i + member.offset
            for k in np.flatnonzero(~inside):
                out[k] = self._boundary(member.family, int(j[k]), p)
        return out

    def _boundary(self, family: int, j: int, p) -> float:
        T = self.template
        value = T.boundary_at(family, j, T.size_of(p))
        if value is None:
            return np.nan  # the expansion refuses such a spec: never reached
        return float(self._boundary_function(value)(*p[:len(T.p_symbols)]))

    def _boundary_function(self, value: sp.Expr) -> Callable:
        functions = self.__dict__.setdefault("_boundary_functions", {})
        if value not in functions:
            functions[value] = sp.lambdify(self.template.p_symbols, value, modules="numpy")
        return functions[value]

    def _function(self, expr: sp.Expr) -> tuple[Callable, tuple[Member, ...]]:
        T = self.template
        members = T.members_in(expr)
        args = (T.t, T.index, list(T.p_symbols), [T.symbol(m) for m in members])
        return compile_numpy(args, [expr]), members

    def _evaluate(self, compiled, i, t, q, q_dot, p) -> np.ndarray:
        f, members = compiled
        values = [self._values(m, i, q, q_dot, p) for m in members]
        (out,) = f(float(t), i.astype(float), p[:len(self.template.p_symbols)], values)
        return np.broadcast_to(np.asarray(out, dtype=float), i.shape)

    # --- compiled templates ---------------------------------------------------------
    @cached_property
    def _forces(self) -> list:
        return [None if e is None else self._function(e.expr) for e in self.template.forces]

    @cached_property
    def _rows(self) -> list:
        return [{"phi": self._function(r.expr), "phi_dot": self._function(r.phi_dot),
                 "b": self._function(r.b),
                 "jac": [(m, self._function(d)) for m, d in r.jac.items()]}
                for r in self.template.rows]

    @cached_property
    def _invariants(self) -> list:
        return [self._function(e.expr) for _, e in self.template.invariants]

    # --- the numeric interface ------------------------------------------------------
    def _constraint_parts(self, t, q, q_dot, p, want: tuple[str, ...]):
        out = {k: np.zeros(self.m) for k in want if k != "jac"}
        A = np.zeros((self.m, self.n)) if "jac" in want else None
        start = 0
        for row, fns in zip(self.template.rows, self._rows, strict=True):
            i = self.row_indices(row)
            rows = start + np.arange(len(i))
            for k in out:
                out[k][rows] = self._evaluate(fns[k], i, t, q, q_dot, p)
            if A is not None:
                for member, f in fns["jac"]:
                    col, inside = self._column(member, i)
                    # np.add.at: two members at one column (a small periodic ring) add up
                    np.add.at(A, (rows[inside], col[inside]),
                              self._evaluate(f, i, t, q, q_dot, p)[inside])
            start += len(i)
        return out, A

    def forces(self, t, q, q_dot, p) -> np.ndarray:
        Q = np.zeros(self.n)
        i = np.arange(1, self.N + 1)
        for f, fn in enumerate(self._forces):
            if fn is not None:
                Q[(i - 1) * self.F + f] = self._evaluate(fn, i, t, q, q_dot, p)
        return Q

    def dynamics(self, t, q, q_dot, p):
        """``(t, q, q_dot, p) -> (M (n,n), Q (n,1), A (m,n), b (m,1))``."""
        q, q_dot, p = (np.asarray(a, dtype=float) for a in (q, q_dot, p))
        parts, A = self._constraint_parts(t, q, q_dot, p, ("b", "jac"))
        return (np.eye(self.n), self.forces(t, q, q_dot, p).reshape(-1, 1), A,
                parts["b"].reshape(-1, 1))

    def position_constraints(self, t, q, q_dot, p):
        """``(t, q, q_dot, p) -> (phi (h,1), phi_q (h,n))``."""
        q, q_dot, p = (np.asarray(a, dtype=float) for a in (q, q_dot, p))
        parts, A = self._constraint_parts(t, q, q_dot, p, ("phi", "jac"))
        return parts["phi"].reshape(-1, 1), A

    def velocity_constraints(self, t, q, q_dot, p):
        """``(t, q, q_dot, p) -> (g (m,1), dg/dq_dot (m,n))``, g = phi_dot."""
        q, q_dot, p = (np.asarray(a, dtype=float) for a in (q, q_dot, p))
        parts, A = self._constraint_parts(t, q, q_dot, p, ("phi_dot", "jac"))
        return parts["phi_dot"].reshape(-1, 1), A

    def mass(self, t, q, q_dot, p):
        """``(t, q, q_dot, p) -> [M (n,n)]`` (the identity)."""
        return [np.eye(self.n)]

    @cached_property
    def _invariant_derivatives(self) -> list:
        """Per invariant: (member, its summand's derivative by that member, compiled)."""
        T = self.template
        return [[(m, self._function(sp.diff(e.expr, T.symbol(m))))
                 for m in T.members_in(e.expr)] for _, e in T.invariants]

    def invariant_gradient(self, t, q, q_dot, p) -> np.ndarray | None:
        """dI_k/dy (n_invariants, 2n), y = (q, q_dot): each summand's derivative by each of
        its members, added at that member's column for every i (a member outside 1..N is
        a boundary value, no coordinate). O(N) per invariant, where the forward
        differences of the scales cost 2n evaluations of an O(N) sum."""
        if not self.template.invariants:
            return None
        q, q_dot, p = (np.asarray(a, dtype=float) for a in (q, q_dot, p))
        i = np.arange(1, self.N + 1)
        G = np.zeros((len(self.template.invariants), 2 * self.n))
        for k, parts in enumerate(self._invariant_derivatives):
            for member, f in parts:
                col, inside = self._column(member, i)
                col = col + (self.n if member.velocity else 0)
                np.add.at(G[k], col[inside], self._evaluate(f, i, t, q, q_dot, p)[inside])
        return G

    @property
    def _invariant_functions(self) -> Callable | None:
        if not self.template.invariants:
            return None

        def invariants(t, q, q_dot, p):
            q, q_dot, p = (np.asarray(a, dtype=float) for a in (q, q_dot, p))
            i = np.arange(1, self.N + 1)
            return [np.array([self._evaluate(f, i, t, q, q_dot, p).sum()
                              for f in self._invariants])]

        return invariants
