"""Parameters given as expressions of earlier ones (``I: m*R**2/4``): how they follow a
parameter that is varied by a sensitivity or a fit.

The spec evaluates every parameter to a constant, so the model treats I as a parameter
of its own; ``--set R=0.6`` re-evaluates I with the new R. A derivative with respect to R
and a fit of R must do the same: d/dR = sum_j d/dp_j dp_j/dR over the parameters p_j
that depend on R (R itself included), and a fitted R sets those p_j. The expressions are
read again from the spec's text with the earlier parameters as symbols; a parameter
whose value is not its expression's (given by ``--set``) is a constant.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from cdyn.engine.errors import CdynError, ExpressionError
from cdyn.engine.spec.expressions import parse_expression
from cdyn.engine.spec.yaml_source import parse_spec_text


class ParameterChain:
    """The dependence of a spec's parameters on each other (see the module).

    Parameters
    ----------
    spec : Spec
    names : tuple of str
        The model's parameter vector's names.
    """

    def __init__(self, spec, names: tuple[str, ...]):
        self.names = tuple(names)
        self._coordinates = list(spec.coordinates)
        symbols = {k: spec.parameters[k] for k in names}
        self.exprs: dict[str, sp.Expr] = {}
        try:
            _, root = parse_spec_text(spec.text, spec.source)
            nodes = root.items.get("parameters")
            items = nodes.items if nodes is not None and nodes.kind == "map" else {}
        except CdynError:
            items = {}
        known: dict[str, sp.Basic] = {}
        values = {s: spec.parameter_values[k] for k, s in symbols.items()}
        for name, node in items.items():
            if name not in symbols:
                continue
            expr = None
            if node.kind == "scalar":
                try:
                    expr = parse_expression(node.text, known)
                except (ExpressionError, ValueError, TypeError):
                    expr = None
            # an expression of earlier parameters that gives the spec's value (a
            # --set value gives another: that parameter is then a constant)
            if expr is not None and expr.free_symbols and sp.simplify(
                    expr.xreplace(values) - spec.parameter_values[name]) == 0:
                self.exprs[name] = expr
            known[name] = symbols[name]
        self._symbols = symbols
        self.initial_exprs = _initial_expressions(root if items else None, spec, known)
        #: Initial entries that use parameters but are not followed by initial_matrix
        #: (an indexed family's ``"x[i]"``, a body's orientation or rates): (field, line,
        #: names of the parameters used); a derivative by one of them must be refused.
        self.unread_initial = _unread_initial_uses(root if items else None, known,
                                                   set(self.initial_exprs))

    def unread_uses(self, target: str) -> list[tuple[str, int]]:
        """(field, line) of every initial entry that depends on ``target`` (directly or
        through a parameter written as an expression of it) and that the derivative of the
        initial state does not follow."""
        moved = set(self.dependents(target))
        return [(field, line) for field, line, used in self.unread_initial if used & moved]

    def dependents(self, target: str) -> dict[str, sp.Expr]:
        """dp_j/d target (symbolic) of every parameter j that depends on ``target``,
        ``target`` itself (1) included (``target`` varies alone: its own expression, if
        it has one, is left)."""
        deriv: dict[str, sp.Expr] = {target: sp.S.One}
        for name in self.names:  # the spec's order: earlier parameters first
            e = self.exprs.get(name)
            if name == target or e is None:
                continue
            d = sum((e.diff(self._symbols[k]) * deriv[k] for k in list(deriv)
                     if self._symbols[k] in e.free_symbols), sp.S.Zero)
            if d != 0:
                deriv[name] = d
        return deriv

    def matrix(self, targets: list[str | None], p: np.ndarray) -> np.ndarray:
        """P (n_parameters, k): P[j, i] = dp_j/d target_i at the parameter vector ``p``
        (a column of zeros for a target that is no parameter: None)."""
        values = {self._symbols[k]: float(v) for k, v in zip(self.names, p, strict=True)}
        P = np.zeros((len(self.names), len(targets)))
        for i, target in enumerate(targets):
            if target is None:
                continue
            for k, d in self.dependents(target).items():
                P[self.names.index(k), i] = float(sp.sympify(d).xreplace(values))
        return P

    def initial_matrix(self, P: np.ndarray, p: np.ndarray) -> np.ndarray:
        """G (2n, k): the derivatives of the given initial values (q, then q_dot) written
        as expressions of parameters, d(given)/d(targets) = (d given/d p) P."""
        spec_coords = self._coordinates
        n = len(spec_coords)
        values = {self._symbols[k]: float(v) for k, v in zip(self.names, p, strict=True)}
        G = np.zeros((2 * n, P.shape[1]))
        for (group, coord), e in self.initial_exprs.items():
            row = spec_coords.index(coord) + (n if group == "q_dot" else 0)
            grad = np.array([float(e.diff(self._symbols[k]).xreplace(values))
                             for k in self.names])
            G[row] = grad @ P
        return G

    def with_values(self, p: np.ndarray, assigned: dict[str, float]) -> np.ndarray:
        """``p`` with ``assigned`` set and every parameter that depends on them
        re-evaluated from its expression (in the spec's order)."""
        p = np.array(p, dtype=float)
        index = {k: j for j, k in enumerate(self.names)}
        for k, v in assigned.items():
            p[index[k]] = v
        moved = set(assigned)
        for name in self.names:
            e = self.exprs.get(name)
            if e is None or name in assigned:
                continue
            used = {k for k in self.names if self._symbols[k] in e.free_symbols}
            if used & moved:
                values = {self._symbols[k]: p[index[k]] for k in used}
                p[index[name]] = float(e.xreplace(values))
                moved.add(name)
        return p


def _initial_expressions(root, spec, symbols: dict) -> dict[tuple[str, str], sp.Expr]:
    """The given initial values (``initial.q``, ``initial.q_dot``) that are expressions
    of parameters giving the spec's values, by (group, coordinate)."""
    out: dict[tuple[str, str], sp.Expr] = {}
    node = root.items.get("initial") if root is not None else None
    if node is None or node.kind != "map":
        return out
    values = {s: spec.parameter_values[k] for k, s in symbols.items()
              if k in spec.parameter_values}
    for group, given in (("q", spec.initial.q), ("q_dot", spec.initial.q_dot)):
        child = node.items.get(group)
        if child is None or child.kind != "map":
            continue
        for key, leaf in child.items.items():
            coord = key[:-4] if group == "q_dot" and key.endswith("_dot") else key
            name = coord + "_dot" if group == "q_dot" else coord
            if leaf.kind != "scalar" or name not in given or coord not in spec.coordinates:
                continue
            try:
                e = parse_expression(leaf.text, symbols)
            except (ExpressionError, ValueError, TypeError):
                continue
            if e.free_symbols and sp.simplify(e.xreplace(values) - given[name]) == 0:
                out[(group, coord)] = e
    return out


def _unread_initial_uses(root, symbols: dict, read: set) -> list[tuple[str, int, set]]:
    """Scalar entries under ``initial`` and ``bodies.<b>.initial`` that are expressions
    of parameters, except the ``initial.q`` / ``initial.q_dot`` entries of ``read``
    ((group, coordinate) pairs followed by :func:`_initial_expressions`)."""
    out: list[tuple[str, int, set]] = []
    if root is None or root.kind != "map":
        return out
    by_symbol = {s: k for k, s in symbols.items()}

    def walk(node, field: str, followed: bool) -> None:
        if node.kind == "map":
            for key, child in node.items.items():
                walk(child, f"{field}.{key}", followed)
        elif node.kind == "seq":
            for i, child in enumerate(node.items):
                walk(child, f"{field}[{i}]", followed)
        elif node.kind == "scalar" and not followed:
            try:
                e = parse_expression(node.text, symbols)
            except (ExpressionError, ValueError, TypeError):
                return
            used = {by_symbol[s] for s in getattr(e, "free_symbols", ()) if s in by_symbol}
            if used:
                out.append((field, node.line, used))

    initial = root.items.get("initial")
    if initial is not None and initial.kind == "map":
        for group, node in initial.items.items():
            if node.kind != "map":
                walk(node, f"initial.{group}", False)
                continue
            for key, leaf in node.items.items():
                coord = key[:-4] if group == "q_dot" and key.endswith("_dot") else key
                walk(leaf, f"initial.{group}.{key}", (group, coord) in read)
    bodies = root.items.get("bodies")
    if bodies is not None and bodies.kind == "map":
        for name, body in bodies.items.items():
            if body.kind == "map" and "initial" in body.items:
                walk(body.items["initial"], f"bodies.{name}.initial", False)
    return out
