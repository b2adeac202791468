"""The velocity of a boundary value: ``x_dot[0]`` where ``x[0]`` is a boundary value.

A boundary value is a known function of time and of the coordinates (``"x[0]": "sin(t)"``,
a wall that moves), so its velocity is its total time derivative,

    d/dt b(q, t) = ∂b/∂t + Σ_k ∂b/∂q_k · q_dot_k,

0 for a constant. :func:`velocity_text` writes it as expression text for the template
that referred to ``x_dot[0]``; the expression parser reads it afterwards like any text.
"""

from __future__ import annotations

import ast
from collections.abc import Callable

import sympy as sp
from sympy.printing.str import StrPrinter

from cdyn.engine.errors import ExpressionError
from cdyn.engine.spec.expressions import parse_expression
from cdyn.engine.spec.family_syntax import TemplateError
from cdyn.engine.spec.reader import VELOCITY_SUFFIX

#: The time symbol's name in the spec language.
TIME = "t"


class _SpecPrinter(StrPrinter):
    """sympy's text, in the spec language's words: Euler's number is ``exp(1)`` (``E`` is
    an ordinary name in a spec)."""

    def _print_Exp1(self, expr):  # noqa: N802 (sympy's printer method name)
        return "exp(1)"


def velocity_text(value: str, shown: str, kind_of: Callable[[str], str | None]) -> str:
    """The total time derivative of the boundary value ``value``, as expression text.

    Parameters
    ----------
    value : str
        The boundary value as rendered (family members written as names: ``x1``).
    shown : str
        The member whose velocity is asked for (``x[0]``), for messages.
    kind_of : callable
        The kind ("coordinate", "velocity", "definition", ...) of a name ``value`` uses;
        None for a name that is a constant here (a parameter).

    Raises
    ------
    TemplateError
        When the value names a velocity or a definition (its derivative would need
        accelerations, or the definition written out), or its derivative is not an
        expression of the spec language (``Max`` gives a step function).
    """
    try:
        tree = ast.parse(value.strip(), mode="eval")
    except SyntaxError:
        raise TemplateError(f"the boundary value of {shown} is not an expression") from None
    calls = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and id(n) not in calls}
    kinds = {name: kind_of(name) for name in used}
    for name in sorted(used):
        kind = kinds[name]
        if kind in ("velocity", "definition"):
            raise TemplateError(
                f"the velocity of {shown} is the time derivative of its boundary value, "
                f"which names the {kind} '{name}': "
                + ("its derivative would need accelerations" if kind == "velocity" else
                   "write the definition out in the boundary value"))
    symbols = {name: sp.Symbol(name, real=True) for name in used}
    symbols.setdefault(TIME, sp.Symbol(TIME, real=True))
    try:
        expr = parse_expression(value, symbols)
    except ExpressionError as exc:
        raise TemplateError(f"the boundary value of {shown}: {exc}") from None
    rate = sp.diff(expr, symbols[TIME])
    for name in sorted(used):
        if kinds.get(name) == "coordinate":
            rate += sp.diff(expr, symbols[name]) * sp.Symbol(name + VELOCITY_SUFFIX, real=True)
    text = _SpecPrinter().doprint(rate)
    readable = {**symbols, **{n + VELOCITY_SUFFIX: sp.Symbol(n + VELOCITY_SUFFIX, real=True)
                              for n in used if kinds.get(n) == "coordinate"}}
    try:
        parse_expression(text, readable)
    except ExpressionError:
        raise TemplateError(f"the velocity of {shown}, the time derivative of its boundary "
                            f"value, is {sp.sstr(rate)}, which is not an expression of the "
                            "spec language") from None
    return text
