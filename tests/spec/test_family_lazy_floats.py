"""The floats of a family's initial values made in bulk (engine/spec/family_lazy_floats.py).

They must be sympy's float of each exact value, bit for bit (the run's start and every
recorded digest depend on them). The references here: ``float()`` of the sympy value at
each index (what the per-value read gives), and for rational values the correctly
rounded double computed in this file from the exact Fraction (round to nearest, ties to
even, by integer arithmetic).
"""

from __future__ import annotations

import math
import random
from fractions import Fraction

import pytest
import sympy as sp
from mpmath.libmp import from_man_exp

from cdyn.engine.spec.document import load_spec
from cdyn.engine.spec.family_lazy_floats import TemplateFloats, nearest_double
from cdyn.engine.spec.float_values import float_values
from tests.helpers import SPECS

i = sp.Symbol("i", integer=True)
#: Large enough that each irrational template has hundreds of values within the margin.
N = 3000
#: One in four values lies within 1/8 ulp of a rounding boundary (2 x 1/8 of an ulp):
#: the share taken from sympy, with binomial slack at N = 3000 (sd about 0.8 %).
FALLBACK_SHARE = (0.18, 0.32)
#: The ring's rate template over fewer indices (its sympy references, made by sympy's
#: sin and cos constructors at every index, take 4 ms apiece).
RING_N = 1000


def _correctly_rounded(x: Fraction) -> float:
    """The double nearest x (ties to even), by integer arithmetic (normal range)."""
    if x == 0:
        return 0.0
    sign, x = (-1.0 if x < 0 else 1.0), abs(x)
    e = x.numerator.bit_length() - x.denominator.bit_length()
    while x >= Fraction(2) ** (e + 1):
        e += 1
    while x < Fraction(2) ** e:
        e -= 1
    scaled = x / Fraction(2) ** (e - 52)  # in [2**52, 2**53)
    m, rest = divmod(scaled.numerator, scaled.denominator)
    twice = 2 * rest
    if twice > scaled.denominator or (twice == scaled.denominator and m % 2):
        m += 1
    return sign * m * 2.0 ** (e - 52)


def _sympy_floats(expr: sp.Expr, ks) -> list[float]:
    return [float(expr.xreplace({i: sp.Integer(k)})) for k in ks]


def _fast(expr: sp.Expr, ks) -> tuple[list[float], int]:
    fast = TemplateFloats(expr, i, lambda k: expr.xreplace({i: sp.Integer(k)}))
    return fast.floats(list(ks)), fast.fallbacks


IRRATIONAL = {
    "chain x": i * sp.cos(sp.pi / 6),
    "ring x": sp.cos(2 * sp.pi * i / N),
    "ring y_dot": (sp.Rational(1, 2) + sp.sin(2 * sp.pi * i / RING_N) / 10)
    * sp.cos(2 * sp.pi * i / RING_N),
    "sqrt": sp.sqrt(i),
    "sine plus pi": sp.sin(i) / 7 + sp.pi,
}
#: Templates whose sympy evaluation carries fewer guard bits than the 1/8-ulp margin
#: needs, with index ranges where a correctly rounded value is not sympy's float (found
#: by review: log at k = 51, tan at k = 3596): every value must be sympy's own.
SYMPY_ONLY = {
    "log": (sp.log(1 + 1 / (i + 1000)), range(1, 121)),
    "tan": (sp.tan(i / 7), range(3560, 3620)),
    "exp": (sp.exp(-i / 100), range(1, 61)),
    "power": (sp.pi ** (i / 500), range(1, 61)),
}
RATIONAL = {
    "chain y": -i * sp.sin(sp.pi / 6),
    "thirds": i / 3,
    "sevenths": (2 * i + 1) / 7,
    "square": i ** 2 / 10,
    "reciprocal": 1 / (i + sp.Rational(1, 3)) - i ** 3,
}


@pytest.mark.parametrize("name", sorted(IRRATIONAL))
def test_irrational_templates_give_sympy_s_floats_at_every_index(name):
    """Every index 1..N: the bulk float is sympy's; about one in four values (those near
    a rounding boundary) was made the sympy way, the rest were not."""
    expr = IRRATIONAL[name]
    ks = range(1, (RING_N if name == "ring y_dot" else N) + 1)
    got, fallbacks = _fast(expr, ks)
    assert got == _sympy_floats(expr, ks)
    # sqrt(i) is a double itself at the 54 perfect squares up to 3000
    assert FALLBACK_SHARE[0] * len(ks) <= fallbacks <= FALLBACK_SHARE[1] * len(ks), fallbacks


@pytest.mark.parametrize("name", sorted(RATIONAL))
def test_rational_templates_are_correctly_rounded_without_sympy(name):
    """Rational in the index: the exact value rounded to the nearest double, which is
    sympy's float of the Rational and the correctly rounded double of the Fraction
    computed here; none of them is made the sympy way."""
    expr = RATIONAL[name]
    ks = range(-N, N + 1) if name != "reciprocal" else range(1, N + 1)
    got, fallbacks = _fast(expr, ks)
    assert fallbacks == 0
    exact = [Fraction(int(v.p), int(v.q)) for v in
             (expr.xreplace({i: sp.Integer(k)}) for k in ks)]
    assert got == [_correctly_rounded(x) for x in exact]
    assert got == _sympy_floats(expr, ks)


def test_a_value_on_a_midpoint_takes_sympy_s_float():
    """2**53 + 2 cos(pi*i/3) is 2**53 + 1 exactly at two indices in six (cos is 1/2
    there), the midpoint of two doubles, which sympy rounds to even (2**53); the
    evaluation sees a value within 2**-100 of it: within the margin, so those values are
    sympy's. At the other four it is 2**53 - 2, 2**53 - 1 or 2**53 + 2, doubles: no
    fallback."""
    expr = 2 ** 53 + 2 * sp.cos(sp.pi * i / 3)
    ks = range(1, 61)
    got, fallbacks = _fast(expr, ks)
    assert fallbacks == 20
    assert got == _sympy_floats(expr, ks)
    exact = [2 ** 53 + Fraction((1, -1, -2, -1, 1, 2)[(k - 1) % 6]) for k in ks]
    assert got == [_correctly_rounded(x) for x in exact]
    assert got[:6] == [2.0 ** 53, 2.0 ** 53 - 1, 2.0 ** 53 - 2, 2.0 ** 53 - 1, 2.0 ** 53,
                       2.0 ** 53 + 2]


def test_a_value_next_to_a_midpoint_takes_sympy_s_float():
    """2**53 + 1 + k sqrt(2)/2**60 is just above a midpoint: the correctly rounded double
    is 2**53 + 2, but sympy rounds it to 57 bits first (2**53 + 1, ties) and then to
    53 (2**53): within the margin, the value is sympy's, not the nearest double."""
    expr = 2 ** 53 + 1 + sp.sqrt(2) * i / 2 ** 60
    got, fallbacks = _fast(expr, range(1, 41))
    assert fallbacks == 40
    assert got == _sympy_floats(expr, range(1, 41)) == [2.0 ** 53] * 40
    # farther from it (k sqrt(2)/8 = 0.18, 0.35, 0.53 ulp past it: 0.18, 0.35 and 0.47
    # from the nearest midpoint, outside the margin): no fallback, the nearest double
    far = 2 ** 53 + 1 + sp.sqrt(2) * i / 4
    got, fallbacks = _fast(far, range(1, 4))
    assert fallbacks == 0 and got == _sympy_floats(far, range(1, 4)) == [2.0 ** 53 + 2] * 3


def test_nearest_double_rounds_to_nearest_outside_the_margin():
    """Random 160-bit values of every scale: within 1/8 ulp of a midpoint None, else the
    correctly rounded double of the exact value (computed here from the Fraction)."""
    rng = random.Random(7)
    for _ in range(3000):
        man = rng.getrandbits(160) | 1 << 159
        exp = rng.randint(-700, 700) - 160
        value = Fraction(man) * Fraction(2) ** exp
        rest = man & ((1 << 107) - 1)  # below the double's last place: 107 bits
        off = abs(Fraction(rest, 1 << 107) - Fraction(1, 2))  # from the midpoint, ulp
        got = nearest_double(from_man_exp(man, exp))
        if off <= Fraction(1, 8):
            assert got is None
        else:
            assert got == _correctly_rounded(value)
    assert nearest_double(from_man_exp(3, -1)) == 1.5  # a double itself
    assert nearest_double(from_man_exp(1, -1074)) is None  # subnormal: sympy's


def test_a_float_in_a_template_takes_sympy_for_every_value():
    """sympy rounds arithmetic with a Float at the Float's precision, so its value at k is
    not the exact one: every value is sympy's."""
    expr = sp.Float(0.1) * i + sp.Float(0.2) * i ** 2
    got, fallbacks = _fast(expr, range(1, 201))
    assert fallbacks == 200 and got == _sympy_floats(expr, range(1, 201))


def test_values_sympy_finds_exact_zero_or_complex_take_sympy():
    """sin(pi*i/2) is exactly 0 at even k (the evaluation's 1e-40 disagrees between the
    precisions); sqrt(i - 20) is imaginary below 20 (sympy's float refuses it)."""
    expr = sp.sin(sp.pi * i / 2) * sp.sqrt(3)
    got, fallbacks = _fast(expr, range(1, 201))
    assert got == _sympy_floats(expr, range(1, 201))
    assert fallbacks >= 100 and got[1::2] == [0.0] * 100
    with pytest.raises(TypeError):
        _fast(sp.sqrt(i - 20), range(1, 40))
    assert _fast(sp.sqrt(i - 20), range(20, 40))[0] == _sympy_floats(sp.sqrt(i - 20),
                                                                        range(20, 40))


@pytest.mark.parametrize("spec, n", [("chain", 3000), ("ring", 1000)])
def test_the_lazy_family_s_floats_are_the_per_value_floats(spec, n):
    """The shipped families read lazily: ``floats`` of every coordinate (and one name
    without a value: NaN) is ``float()`` of each sympy value, as the per-value read
    (and so the ordinary read, tests/spec/test_family_lazy.py) gives them."""
    lazy = load_spec(SPECS / "families" / f"{spec}.yaml", overrides={"N": str(n)})
    for values, suffix in ((lazy.initial.q, ""), (lazy.initial.q_dot, "_dot")):
        keys = [c + suffix for c in lazy.coordinates] + ["nothing"]
        got = values.floats(keys)
        assert got[:-1] == [float(values[key]) for key in keys[:-1]]
        assert math.isnan(got[-1])
        irrational = 1 if spec == "chain" and suffix == "" else \
            0 if spec == "chain" else 2  # templates of this map not rational in i
        assert values.fallbacks <= 0.32 * irrational * n


def test_the_ring_s_indexed_parameter_floats_are_the_per_value_floats():
    """theta1 .. thetaN and rate1 .. rateN (rate naming theta) and the plain values: the
    bulk floats (made once, kept for the next caller) are ``float()`` of each value;
    a plain mapping gives the same through ``float_values``."""
    lazy = load_spec(SPECS / "families" / "ring.yaml", overrides={"N": "1000"})
    values = lazy.parameter_values
    keys = list(values)
    assert len(keys) == 5 + 2 * 1000
    got = float_values(values)
    assert list(got) == keys
    assert list(got.values()) == [float(values[k]) for k in keys]
    assert 0 < values.fallbacks <= 0.32 * 2 * 1000  # theta: 2 pi k/N; rate: w + a sin
    again = values.fallbacks
    assert float_values(values, keys[::-1]) == dict(reversed(got.items()))
    assert values.fallbacks == again  # nothing made twice
    plain = {"a": sp.Rational(1, 3), "b": sp.sqrt(2)}
    assert float_values(plain) == {"a": 1 / 3, "b": math.sqrt(2)}


@pytest.mark.parametrize("name", sorted(SYMPY_ONLY))
def test_functions_outside_the_margin_argument_take_sympy_s_float(name):
    """tan, exp, log and non-integer powers are evaluated by sympy at every index, so the
    floats are sympy's even where the exact value rounds to another double."""
    expr, ks = SYMPY_ONLY[name]
    got, fallbacks = _fast(expr, ks)
    assert fallbacks == len(ks)
    assert got == _sympy_floats(expr, ks)

