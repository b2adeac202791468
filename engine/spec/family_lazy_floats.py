"""The floats of a template's exact values at many indices, without sympy per value.

A large family's initial values are read as floats (:mod:`cdyn.engine.numeric.initial`)
and must be, bit for bit, ``float(templates.at(expr, k))``: sympy's float of the exact
value at index k (:mod:`.family_lazy_values`). Making that sympy value costs 0.1-0.3 ms
(``xreplace`` rebuilds ``k*sqrt(3)/2``: ``Mul.flatten``, assumptions), 2 s of the chain's
setup at N = 3000. Here each template is turned once into a function of k in mpmath's
raw arithmetic (:func:`compile_template`: a walk of the sympy tree rather than
``lambdify``, so each operation names its precision, mpmath's global context is left as
it is, no source is generated and run, and the parts without the index are evaluated
once), and each value is:

1. exact where the template is rational in the index (integers, rationals, sums,
   products, integer powers): its exact Fraction rounded to the nearest double
   (``int / int`` is correctly rounded, as is sympy's ``float(Rational)``: mpmath's
   division to 53 bits, round to nearest, ties to even);
2. otherwise evaluated at 120 and at 160 bits; where the two differ by more than
   2**-100 of the value (cancellation, an exact zero sympy finds and the evaluation
   does not) or either fails (a complex value, a division by zero), sympy's float;
3. rounded to the nearest double, unless the 160-bit value lies within 1/8 of a unit in
   the last place (ulp) of a rounding boundary (the midpoint of two neighbouring
   doubles): then sympy's float.

Why 1/8 ulp is a safe margin (sympy 1.14, ``core/evalf.py``; ``Expr.__float__`` is
``float(self.evalf())``): ``evalf()`` at 15 digits is ``evalf(self, prec + 4)`` with
prec = 53, i.e. 4 guard bits: a value at 57 bits and its accuracy acc (bits), rounded
to nearest at min(53, acc) bits (``Float._new``) and converted exactly. The last
rounding to 57 bits is at most 1/32 ulp of the double; what it rounds is within 2**-57
of the value's magnitude (rounded up to a power of two), 1/16 ulp, by evalf's accuracy
target: 3/32 ulp in all. A value farther than 1/8 ulp from a midpoint is on the same
side of it as sympy's 57-bit value, so both round to the same double (the 1/32 ulp left
covers our 160-bit value's error, about 2**-47 ulp). The operations' own errors are
smaller still: ``evalf_mul`` evaluates each of n factors at prec + n + 5 >= 64 bits and
multiplies the mantissas exactly before its one rounding (n 2**-10 ulp); ``evalf_pow``
takes an integer power or a square root of a base at prec + 5 bits; ``evalf_trig`` the
argument at prec + 20 bits and repeats near a root; ``evalf_add`` adds terms at
prec + 10 = 67 bits exactly, its accuracy estimated from the largest term's error (not
their sum), restarting at a higher precision under 57 bits: with at most
:data:`CANCELLATION_BITS` of cancellation (a sum with more takes sympy here; ``xreplace``
keeps a template's terms, merging the rational ones exactly) n terms' errors come to
n 2**-8 ulp. About one value in four lies within the margin (2 x 1/8 of an ulp) and is
made the sympy way; values exact at 53 bits or fewer (``-k/2``) and rational templates
never are.

Templates with a Float (``0.5*i``) take sympy for every value: sympy's arithmetic with
a Float rounds at each step at the Float's precision, so its value at k is not the exact
one. So does a function not listed in :data:`_FUNCTIONS` (sin and cos; tan, exp,
log and powers other than integers and 1/2 are not covered by the argument above), and
any value outside the
normal range of a double (below 2**-1021 or from 2**1023: subnormals round twice).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from fractions import Fraction

import sympy as sp
from mpmath.libmp import (
    from_int,
    from_rational,
    mpf_add,
    mpf_cos,
    mpf_e,
    mpf_mul,
    mpf_pi,
    mpf_pow_int,
    mpf_sin,
    mpf_sqrt,
    mpf_sub,
    round_nearest,
)

#: The two working precisions (bits) whose agreement is the evaluation's error check.
PRECISIONS = (120, 160)
#: The two evaluations must agree to this many bits of the value (2**-100 relative:
#: far below the 2**-57 the margin needs, see the module docstring).
AGREEMENT_BITS = 100
#: Half-width of the band around a rounding boundary that takes sympy's float, as a
#: power of two of an ulp: 2**-3 = 1/8 ulp (the module docstring says why).
MARGIN_LOG2_ULP = 3
#: The normal range of a double by the binary exponent of the value's magnitude
#: (``exp + bitcount`` of an mpf, 2**(m-1) <= |v| < 2**m): below, subnormals (two
#: roundings in sympy's conversion); above, overflow.
MIN_MAG, MAX_MAG = -1020, 1023
#: A sum more than this many bits smaller than its largest term takes sympy's float:
#: sympy's accuracy estimate of a sum (``add_terms``: the largest term's error, not the
#: sum of them) is then least sure (see the module docstring).
CANCELLATION_BITS = 6
#: Bits of a double's significand.
DOUBLE_BITS = 53

#: The functions evaluated, those whose sympy evaluation the margin argument covers
#: (``evalf_trig``: the argument at prec + 20 bits). tan, exp, log and powers other than
#: integers and square roots take sympy's float: their evalf carries fewer guard bits
#: (tan's argument at prec + 5 bits; log of a Rational rounded down, its cancellation
#: corrected only below 2**-10), and the fast path differed from sympy's float there
#: (log(1 + 1/(i + 1000)) at 6 of 20000 indices, tan(i/7) at 36 of 5000).
_FUNCTIONS = {sp.sin: mpf_sin, sp.cos: mpf_cos}
#: What an evaluation may raise at one index: that value takes sympy's float.
_EVALUATION_ERRORS = (ArithmeticError, ValueError)

#: An mpf value (sign, mantissa, exponent, bitcount) as mpmath's raw arithmetic has it.
Mpf = tuple


class Cancellation(ArithmeticError):
    """A sum far smaller than its largest term at one index (sympy's float there)."""


class Unsupported(Exception):
    """A template the fast path does not evaluate (every value takes sympy's float)."""


def compile_template(expr: sp.Expr, index: sp.Symbol, prec: int) -> Callable[[int], Mpf]:
    """``expr`` as a function of the index value k, evaluated at ``prec`` bits.

    The parts of ``expr`` without the index are evaluated once, here.

    Parameters
    ----------
    expr : sympy.Expr
        A template (its only free symbol the index).
    index : sympy.Symbol
    prec : int
        Working precision, bits; every operation rounds to nearest at it.

    Raises
    ------
    Unsupported
        A Float, a function or a node not evaluated here.
    """
    if index not in expr.free_symbols:
        value = _constant(expr, prec)
        return lambda k: value
    if expr == index:
        return from_int
    return _operation(expr, index, prec)


def _operation(expr: sp.Expr, index: sp.Symbol, prec: int) -> Callable[[int], Mpf]:
    """A sum, product, power or function of :data:`_FUNCTIONS` as a function of k."""
    args = expr.args
    if isinstance(expr, (sp.Add, sp.Mul)):
        op = mpf_add if isinstance(expr, sp.Add) else mpf_mul
        parts = [compile_template(a, index, prec) for a in args if index in a.free_symbols]
        fixed = [_constant(a, prec) for a in args if index not in a.free_symbols]
        if fixed:  # the constant terms (factors) added (multiplied) once, here
            c = functools.reduce(lambda x, y: op(x, y, prec, round_nearest), fixed)
            parts.insert(0, lambda k: c)
        first, rest = parts[0], parts[1:]
        if op is mpf_mul:
            def product(k: int) -> Mpf:
                value = first(k)
                for part in rest:
                    value = mpf_mul(value, part(k), prec, round_nearest)
                return value
            return product

        def total(k: int) -> Mpf:
            value = first(k)
            largest = _magnitude_mpf(value)
            for part in rest:
                term = part(k)
                largest = max(largest, _magnitude_mpf(term))
                value = mpf_add(value, term, prec, round_nearest)
            if not value[1] or _magnitude_mpf(value) < largest - CANCELLATION_BITS:
                raise Cancellation(expr)
            return value
        return total
    if isinstance(expr, sp.Pow):
        base = compile_template(args[0], index, prec)
        exponent = args[1]
        if exponent.is_Integer:
            p = int(exponent)
            return lambda k: mpf_pow_int(base(k), p, prec, round_nearest)
        if exponent is sp.S.Half:
            return lambda k: mpf_sqrt(base(k), prec, round_nearest)
        raise Unsupported("Pow")  # see _FUNCTIONS
    function = _FUNCTIONS.get(expr.func)
    if function is not None and len(args) == 1:
        argument = compile_template(args[0], index, prec)
        return lambda k: function(argument(k), prec, round_nearest)
    raise Unsupported(type(expr).__name__)


def _constant(expr: sp.Expr, prec: int) -> Mpf:
    """The value of an index-free part at ``prec`` bits."""
    if isinstance(expr, sp.Float):
        raise Unsupported("Float")
    if expr.is_Rational:
        return from_rational(int(expr.p), int(expr.q), prec, round_nearest)
    if expr is sp.pi:
        return mpf_pi(prec, round_nearest)
    if expr is sp.E:
        return mpf_e(prec, round_nearest)
    if not expr.args:
        raise Unsupported(type(expr).__name__)
    return _operation(expr, _NO_INDEX, prec)(0)


#: The index of an index-free walk (a constant has no free symbols, so any symbol does).
#: Not a Dummy: creating one at import advances sympy's global Dummy counter, and the
#: order of the Dummies the derivation makes later follows it; a Dummy here changed the
#: rounding of the first run in a process of specs/bodies/ball_on_turntable.yaml
#: (tests/benchmarks/bit_identity.py found it).
_NO_INDEX = sp.Symbol("cdyn_no_index")


def compile_rational(expr: sp.Expr, index: sp.Symbol) -> Callable[[int], Fraction] | None:
    """``expr`` as an exact function of k where it is rational in k (integers,
    rationals, the index, sums, products, integer powers), else None."""
    if expr == index:
        return Fraction
    if expr.is_Rational:
        value = Fraction(int(expr.p), int(expr.q))
        return lambda k: value
    if isinstance(expr, (sp.Add, sp.Mul)):
        parts = [compile_rational(a, index) for a in expr.args]
        if None in parts:
            return None
        if isinstance(expr, sp.Add):
            return lambda k: sum((part(k) for part in parts), Fraction(0))
        return lambda k: math.prod((part(k) for part in parts), start=Fraction(1))
    if isinstance(expr, sp.Pow) and expr.args[1].is_Integer:
        base, p = compile_rational(expr.args[0], index), int(expr.args[1])
        return None if base is None else (lambda k: base(k) ** p)
    return None


def nearest_double(value: Mpf) -> float | None:
    """The double nearest ``value`` (an mpf), or None where ``value`` lies within the
    margin (:data:`MARGIN_LOG2_ULP`) of a rounding boundary, is zero, or is outside the
    normal range of a double."""
    sign, man, exp, bc = value
    if not man or not MIN_MAG <= exp + bc <= MAX_MAG:
        return None
    if bc <= DOUBLE_BITS:  # a double itself
        return math.ldexp(-man if sign else man, exp)
    below = bc - DOUBLE_BITS  # bits below the double's last place
    kept, rest = man >> below, man & ((1 << below) - 1)  # rest: in 2**-below ulp
    half = 1 << (below - 1)  # the midpoint above kept; the margin: 2**-3 ulp
    if abs(rest - half) <= half >> (MARGIN_LOG2_ULP - 1):
        return None
    kept += rest > half  # nearest (a carry to 2**53 is still exact: ldexp below)
    return math.ldexp(-kept if sign else kept, exp + below)


def _agree(a: Mpf, b: Mpf) -> bool:
    """``a`` and ``b`` (nonzero) agree to :data:`AGREEMENT_BITS` bits of ``b``."""
    diff = mpf_sub(a, b, 64, round_nearest)
    return not diff[1] or diff[2] + diff[3] <= b[2] + b[3] - AGREEMENT_BITS


class TemplateFloats:
    """The floats of one template's exact values at many indices.

    Parameters
    ----------
    expr : sympy.Expr
        The template (its only free symbol, if any, the index).
    index : sympy.Symbol
    exact : callable
        k -> the exact sympy value at k (``IndexedTemplates.at``): the fallback's.

    Attributes
    ----------
    fallbacks : int
        How many values the last :meth:`floats` call took from sympy.
    """

    def __init__(self, expr: sp.Expr, index: sp.Symbol, exact: Callable[[int], sp.Expr]):
        self._expr, self._exact, self.fallbacks = expr, exact, 0
        self._constant: float | None = None
        self._rational = self._evaluators = None
        if index not in expr.free_symbols:
            self._constant = float(expr)
            return
        self._rational = compile_rational(expr, index)
        if self._rational is None:
            try:
                self._evaluators = [compile_template(expr, index, prec)
                                    for prec in PRECISIONS]
            except _EVALUATION_ERRORS + (Unsupported,):
                self._evaluators = None  # every value sympy's

    def floats(self, ks: Sequence[int]) -> list[float]:
        """``float(exact(k))`` for each k of ``ks``, bit for bit."""
        self.fallbacks = 0
        if self._constant is not None:
            return [self._constant] * len(ks)
        return [self._float(k) for k in ks]

    def _float(self, k: int) -> float:
        value = self._fast(k)
        if value is None:
            self.fallbacks += 1
            return float(self._exact(k))
        return value

    def _fast(self, k: int) -> float | None:
        try:
            if self._rational is not None:
                x = self._rational(k)
                if not x:
                    return 0.0  # exact: sympy's float(0) too
                # int / int: correctly rounded (a subnormal: sympy rounds twice)
                return x.numerator / x.denominator if \
                    MIN_MAG <= _magnitude(x) <= MAX_MAG else None
            if self._evaluators is None:
                return None
            low, high = (evaluate(k) for evaluate in self._evaluators)
        except _EVALUATION_ERRORS:
            return None
        if not high[1] or not low[1] or not _agree(low, high):
            return None
        return nearest_double(high)


def _magnitude_mpf(value: Mpf) -> int:
    """m with 2**(m-1) <= |value| < 2**m (an mpf; very small for zero)."""
    return value[2] + value[3] if value[1] else -(1 << 62)


def _magnitude(x: Fraction) -> int:
    """m with 2**(m-2) < |x| < 2**m (from bit lengths: the normal-range test's slack)."""
    return abs(x.numerator).bit_length() - x.denominator.bit_length() + 1
