"""``sin`` and ``cos`` of a rational multiple of pi as sympy builds them, without its search.

The exact values of a family's templates at each index (:mod:`.family_lazy_values`)
include ``sin(pi*k/5000)`` for every k: sympy's constructor looks for a closed form of
each (``sin.eval``, ``cos.eval``), about 1-3 ms apiece, 27 s for the ring's ``rate[i]``
at N = 10,000. For a denominator q without closed forms that search only moves the
argument into [0, pi/2] by the symmetries (sin(-x) = -sin(x), sin(x) = sin(pi - x),
...) and returns the function of the moved argument unevaluated (sympy 1.14,
``functions/elementary/trigonometric.py``: ``sin.eval`` and ``cos.eval``, the branch of
a rational ``_pi_coeff``; ``q > 12`` and q not in ``_table2()`` return None). Here those
same steps are taken with the same sympy operations, and the function is built
unevaluated: the same expression (``tests/spec/test_family_lazy.py`` compares it with
the constructor's for every k at N = 10,000), so the same float. Any other argument, a
denominator near a closed form, or another sympy version: the constructor itself.
"""

from __future__ import annotations

import sympy as sp

#: The sympy version whose ``sin.eval`` / ``cos.eval`` the steps below are.
SYMPY_VERSION = "1.14.0"
try:   # a private table of that version: another version may not have it
    from sympy.functions.elementary.trigonometric import _table2
    #: Denominators with closed forms: the table of ``cos.eval``; q <= 12 has more.
    _CLOSED_FORM_Q: frozenset | None = frozenset(_table2())
except ImportError:   # the shortcut is off: the constructor for every argument
    _CLOSED_FORM_Q = None
#: Every denominator up to this one takes the constructor (sin(x pi) asks cos of
#: (x + 3/2) pi, whose denominator is q/2, q or 2q: all past 12 from q > 24 on).
_SMALL_Q = 24


def trig_at(function: sp.Basic, argument: sp.Expr) -> sp.Expr:
    """``function.func(argument)`` as sympy's constructor gives it.

    Parameters
    ----------
    function : sympy.Basic
        An applied function (its ``func`` is the one built: ``sin``, ``cos`` or other).
    argument : sympy.Expr
        Its argument, exact.
    """
    c = _pi_multiple(argument)
    if c is None or _CLOSED_FORM_Q is None or sp.__version__ != SYMPY_VERSION or \
            function.func not in (sp.sin, sp.cos):
        return function.func(argument)
    q = c.q
    if q <= _SMALL_Q or {q, 2 * q} & _CLOSED_FORM_Q or \
            (q % 2 == 0 and q // 2 in _CLOSED_FORM_Q):
        return function.func(argument)
    return _sin(c) if function.func is sp.sin else _cos(c)


def _pi_multiple(argument: sp.Expr) -> sp.Rational | None:
    """c of an argument ``c*pi`` (c rational, not an integer), else None."""
    if isinstance(argument, sp.Mul) and len(argument.args) == 2 and \
            argument.args[1] is sp.pi and argument.args[0].is_Rational and \
            not argument.args[0].is_Integer:
        return argument.args[0]
    return None


def _sin(c: sp.Rational) -> sp.Expr:
    """sympy's ``sin(c*pi)`` for a denominator without closed forms."""
    if c < 0:  # could_extract_minus_sign: -sin(-x)
        return -_sin(-c)
    x = c % 2  # _pi_coeff
    if x > 1:
        return -_sin(x % 1)
    if 2 * x > 1:
        return _sin(1 - x)
    # cos((x + 3/2) pi) is a cos (no closed form): sin(x pi), x the reduced coefficient
    return sp.sin(x * sp.pi, evaluate=False)


def _cos(c: sp.Rational) -> sp.Expr:
    """sympy's ``cos(c*pi)`` for a denominator without closed forms."""
    if c < 0:  # could_extract_minus_sign: cos(-x)
        return _cos(-c)
    x = c % 2  # _pi_coeff
    p = x.p % (2 * x.q)
    if p > x.q:
        return -_cos(x - 1)
    if 2 * p > x.q:
        return -_cos(1 - x)
    return sp.cos(c * sp.pi, evaluate=False)  # no closed form: the argument as given
