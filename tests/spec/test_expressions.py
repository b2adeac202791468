"""The safe expression parser (cdyn.engine.spec.expressions).

Every expectation below is written from the spec language rules (specs/README.md) and
the parser's documented bounds, not read back from the parser: the whitelist of
constructs, the refusals (with the text a user sees), the resource bounds, and the
results, which are compared with sympy objects built directly by the test.
"""

from __future__ import annotations

import time

import pytest
import sympy as sp

from cdyn.engine.errors import ExpressionError
from cdyn.engine.spec.expressions import parse_expression
from tests.helpers import hang_limit
from tests.spec.helpers import FAST, NAMES, parse, t, x, y, z


def refused(text, match, names=None):
    with pytest.raises(ExpressionError, match=match):
        parse(text, names)


# --------------------------------------------------------------------------------------
# Whitelisted constructs: one test per construct, result built directly with sympy.
# --------------------------------------------------------------------------------------


def test_integer_literal():
    value = parse("42")
    assert value == sp.Integer(42)
    assert isinstance(value, sp.Integer)


def test_decimal_literal_is_the_exact_rational():
    value = parse("0.1")
    assert isinstance(value, sp.Rational)
    assert value == sp.Rational(1, 10)
    assert not value.is_Float


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("2.5", sp.Rational(5, 2)),
        ("1e-10", sp.Rational(1, 10**10)),
        ("2.5e3", sp.Integer(2500)),
        ("0.125", sp.Rational(1, 8)),
        ("1.1 + 2.2", sp.Rational(33, 10)),  # exact: no binary floating-point residue
    ],
)
def test_decimal_literals_are_exact(text, expected):
    value = parse(text)
    assert value == expected
    assert not value.has(sp.Float)


def test_python_numbers_are_accepted_as_given():
    assert parse(3) == sp.Integer(3)
    assert parse(0.1) == sp.Rational(1, 10)


def test_declared_name_is_the_given_object():
    assert parse("x") is x
    # A definition maps a name to an expression: the name stands for that expression.
    assert parse("r2", {"r2": x**2 + y**2}) == x**2 + y**2


def test_time_and_pi():
    assert parse("t") == t
    assert parse("pi") == sp.pi
    assert parse("pi/6") == sp.pi / 6


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("x + y", x + y),
        ("x - y", x - y),
        ("x * y", x * y),
        ("x / y", x / y),
        ("x ** 2", x**2),
        ("x ** y", x**y),
        ("-x", -x),
        ("+x", x),
        ("-(x + 1)", -(x + 1)),
        ("2 ** -1", sp.Rational(1, 2)),
        ("x**2 + 3*x*y - y/4", x**2 + 3 * x * y - y / 4),
        ("(x + y) * (x - y)", (x + y) * (x - y)),
        ("-x**2", -(x**2)),  # ** binds tighter than unary minus, as in Python
        ("2**3**2", sp.Integer(2) ** 9),  # ** is right-associative
        ("x - y - z", x - y - z),  # - is left-associative
        ("x / y / z", x / (y * z)),
    ],
)
def test_arithmetic_operators(text, expected):
    assert parse(text) == expected


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("sin(x)", sp.sin(x)),
        ("cos(x)", sp.cos(x)),
        ("tan(x)", sp.tan(x)),
        ("asin(x)", sp.asin(x)),
        ("acos(x)", sp.acos(x)),
        ("atan(x)", sp.atan(x)),
        ("atan2(y, x)", sp.atan2(y, x)),
        ("sinh(x)", sp.sinh(x)),
        ("cosh(x)", sp.cosh(x)),
        ("tanh(x)", sp.tanh(x)),
        ("asinh(x)", sp.asinh(x)),
        ("acosh(x)", sp.acosh(x)),
        ("atanh(x)", sp.atanh(x)),
        ("exp(x)", sp.exp(x)),
        ("log(x)", sp.log(x)),
        ("sqrt(x)", sp.sqrt(x)),
        ("Abs(x)", sp.Abs(x)),
        ("sign(x)", sp.sign(x)),
        ("Min(x, y, 1)", sp.Min(x, y, 1)),
        ("Max(x, y)", sp.Max(x, y)),
        ("Min(x)", x),
        ("exp(1)", sp.E),  # Euler's number is written exp(1)
        ("sin(pi/6)", sp.Rational(1, 2)),
        ("sqrt(2)*sqrt(2)", sp.Integer(2)),
    ],
)
def test_whitelisted_functions(text, expected):
    assert parse(text) == expected


# --------------------------------------------------------------------------------------
# Refused constructs, with the message a user sees.
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["x.real", "sin.__globals__", "x.__class__", "(1).real"])
def test_attributes_refused(text):
    refused(text, "attribute access is not allowed")


def test_attribute_call_refused():
    refused("x.subs(x, 1)", "attribute access is not allowed")


@pytest.mark.parametrize("text", ["x[0]", "x[1:2]"])
def test_subscripts_refused(text):
    refused(text, "indexing is not allowed")


@pytest.mark.parametrize("text", ["'abc'", '"x"', "b'x'", "x + 'a'"])
def test_string_literals_refused(text):
    refused(text, "string literals are not allowed")


def test_lambda_refused():
    refused("lambda: 1", "lambdas are not allowed")
    refused("(lambda u: u)(x)", "only calls of whitelisted functions are allowed|lambdas")


@pytest.mark.parametrize(
    "text", ["[u for u in (1, 2)]", "{u for u in (1, 2)}", "{u: 1 for u in (1, 2)}",
             "sin(u for u in (1, 2))"],
)
def test_comprehensions_refused(text):
    refused(text, "comprehensions are not allowed")


def test_keyword_arguments_refused():
    refused("sin(x=1)", r"keyword arguments are not allowed \(in sin\)")
    refused("Max(x, evaluate=False)", "keyword arguments are not allowed")


def test_fstrings_refused():
    refused("f'{x}'", "f-strings are not allowed")


@pytest.mark.parametrize("text", ["1j", "2 + 3j", "x*1J"])
def test_complex_literals_refused(text):
    refused(text, "complex numbers are not allowed")


@pytest.mark.parametrize("text", ["True", "False", "None"])
def test_boolean_and_none_literals_refused(text):
    refused(text, f"'{text}' is not allowed")


def test_python_boolean_value_refused():
    with pytest.raises(ExpressionError, match="boolean"):
        parse_expression(True, NAMES)


@pytest.mark.parametrize("text", ["x and y", "x or y"])
def test_boolean_operators_refused(text):
    refused(text, "boolean operators are not allowed")


def test_not_refused():
    refused("not x", "operator 'not' is not allowed")


def test_conditional_expression_refused():
    refused("x if y else z", "conditional expressions are not allowed")


def test_walrus_refused():
    refused("(u := 1)", "assignment expressions are not allowed")


@pytest.mark.parametrize(
    ("text", "match"),
    [("[x, y]", "lists are not allowed"), ("(x, y)", "tuples are not allowed"),
     ("{x: 1}", "dicts are not allowed"), ("{x}", "sets are not allowed"),
     ("Max(*x)", "starred arguments are not allowed")],
)
def test_containers_refused(text, match):
    refused(text, match)


@pytest.mark.parametrize("name", ["w", "foo", "x_dot", "oo", "zoo", "nan", "Symbol"])
def test_undeclared_names_refused(name):
    refused(name, f"undeclared name '{name}'")


@pytest.mark.parametrize("name", ["eval", "exec", "open", "__import__", "factorial",
                                  "compile", "getattr", "print", "Symbol", "sympify"])
def test_unknown_functions_refused(name):
    refused(f"{name}(1)", f"unknown function '{name}'")


@pytest.mark.parametrize("name", ["__builtins__", "__class__", "__import__", "__dict__"])
def test_dunder_names_refused(name):
    refused(name, f"undeclared name '{name}'")


def test_declared_name_is_not_callable():
    refused("x(1)", "'x' is not a function")


def test_function_without_call_refused():
    refused("sin", "function 'sin' must be called")
    refused("sin + 1", "function 'sin' must be called")


def test_calling_a_call_refused():
    refused("sin(x)(1)", "only calls of whitelisted functions are allowed")


def test_caret_refused_with_hint():
    refused("x^2", r"operator '\^' is not allowed \(use \*\* for powers\)")


def test_modulo_refused():
    refused("x % 2", "operator '%' is not allowed")


def test_floor_division_refused():
    refused("x // 2", "operator '//' is not allowed")


@pytest.mark.parametrize(
    ("text", "op"), [("x & y", "&"), ("x | y", r"\|"), ("x << 1", "<<"), ("x >> 1", ">>"),
                     ("x @ y", "@"), ("~x", "~")],
)
def test_other_operators_refused(text, op):
    refused(text, f"operator '{op}' is not allowed")


@pytest.mark.parametrize("text", ["x < 1", "x == y", "x != y", "x >= 0", "0 < x < 1",
                                  "x is y", "x in y"])
def test_comparisons_refused(text):
    refused(text, "comparisons are not allowed")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("sin()", r"sin takes 1 argument\(s\), got 0"),
        ("sin(x, y)", r"sin takes 1 argument\(s\), got 2"),
        ("sqrt(x, 2)", r"sqrt takes 1 argument\(s\), got 2"),
        ("log(x, 10)", r"log takes 1 argument\(s\), got 2"),
        ("atan2(x)", r"atan2 takes 2 argument\(s\), got 1"),
        ("atan2(x, y, z)", r"atan2 takes 2 argument\(s\), got 3"),
        ("Min()", r"Min takes at least 1 argument\(s\), got 0"),
        ("Max()", r"Max takes at least 1 argument\(s\), got 0"),
    ],
)
def test_wrong_arities_refused(text, match):
    refused(text, match)


@pytest.mark.parametrize(
    ("text", "match"),
    [("", "empty expression"), ("   ", "empty expression"), ("x +", "invalid syntax"),
     ("import os", "invalid syntax"), ("x = 1", "invalid syntax"), ("x; y", "invalid syntax"),
     ("(x", "invalid syntax"), ("x\x00", "NUL")],
)
def test_malformed_text_refused(text, match):
    refused(text, match)


def test_non_string_refused():
    with pytest.raises(ExpressionError, match="expected an expression string, got list"):
        parse_expression(["x"], NAMES)


# --------------------------------------------------------------------------------------
# Resource bombs: refused, each in well under a second.
# --------------------------------------------------------------------------------------

BOMBS = [
    pytest.param("2**(10**100)", "too large", id="2**(10**100)"),
    pytest.param("9**9**9", "too large", id="9**9**9"),
    pytest.param("((2**999)**999)**999", "too large", id="((2**999)**999)**999"),
    pytest.param("(-3)**(10**100)", "too large", id="(-3)**(10**100)"),
    pytest.param("2**-(10**100)", "too large", id="2**-(10**100)"),
    pytest.param("(1/3)**(10**9)", "too large", id="(1/3)**(10**9)"),
    pytest.param("2.5**(10**9)", "too large", id="2.5**(10**9)"),
    pytest.param("x**(10**9)", "too large", id="x**(10**9)"),
    pytest.param("1" + "0" * 4000, "too large", id="4000-digit-literal"),
    pytest.param("1" + "0" * 5000, "too large|invalid syntax", id="5000-digit-literal"),
    pytest.param("0x" + "f" * 2000, "too large", id="8000-bit-hex-literal"),
    pytest.param("3**2000 * 3**2000 * 3**2000", "too large", id="product-of-big-powers"),
    pytest.param("factorial(10**9)", "unknown function 'factorial'", id="factorial(10**9)"),
    pytest.param("-" * 20_000 + "1", "too long|too deeply nested", id="20000-unary-minus"),
    pytest.param("-" * 5_000 + "1", "too long|too deeply nested|too many terms",
                 id="5000-unary-minus"),
    pytest.param("+".join(["x"] * 3_000), "too many terms|too deeply nested",
                 id="3000-term-sum"),
    pytest.param("+".join(f"{i}*x" for i in range(1_500)), "too many terms|too deeply nested",
                 id="1500-products-sum"),
    pytest.param("(" * 300 + "x" + ")" * 300, "nested", id="300-nested-parentheses"),
    pytest.param("sin(" * 100 + "x" + ")" * 100, "nested", id="100-nested-calls"),
    pytest.param("x**" * 100 + "x", "nested", id="100-power-tower"),
    pytest.param("x+" * 50_000 + "x", "too long", id="100kB-expression"),
    pytest.param(" " * 50_000 + "x" + " " * 50_000 + "+1", "too long", id="100kB-of-spaces"),
]


@pytest.mark.parametrize(("text", "match"), BOMBS)
def test_resource_bombs_refused_fast(text, match):
    start = time.perf_counter()
    with pytest.raises(ExpressionError, match=match):
        parse(text)
    assert time.perf_counter() - start < hang_limit(FAST)


def test_moderate_exact_numbers_are_still_fine():
    # Bounds must not refuse ordinary exact arithmetic.
    assert parse("2**64") == sp.Integer(2) ** 64
    assert parse("10**300 / 10**299") == 10
    assert parse("x**100") == x**100
    assert parse("(1/2)**20") == sp.Rational(1, 2**20)


# Regression: sympy rewrites exp(n*log(2)) as the exact integer 2**n; a big n is refused.
def test_exp_of_log_times_big_integer_refused():
    refused("exp(log(2)*10**5)", "too large")


# Regression: a power of a product with a huge exact coefficient is refused, not expanded.
def test_power_of_product_with_big_coefficient_refused():
    refused("(3**100*x)**10000", "too large")


# --------------------------------------------------------------------------------------
# Results: undefined, infinite, non-real.
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["1/0", "log(0)", "x/0", "0**-1", "1/(x - x)", "(1/0)*0",
                                  "tan(pi/2)", "sqrt(1/0)"])
def test_undefined_or_infinite_results_refused(text):
    refused(text, "undefined or infinite")


@pytest.mark.parametrize("text", ["sqrt(-1)", "log(-1)", "(-1)**(1/2)", "(-4)**1.5",
                                  "x + sqrt(-4)", "acosh(0)"])
def test_non_real_results_refused(text):
    refused(text, "not real-valued")


# Regression: constants that sympy evaluates to non-real values (no explicit I) are refused.
@pytest.mark.parametrize("text", ["asin(2)", "acos(3)", "atanh(2)", "(-8)**(1/3)",
                                  "(-1)**(1/3)"])
def test_non_real_constants_without_explicit_I_refused(text):
    refused(text, "not real-valued")


# Regression: Min/Max of a non-real or infinite argument is refused, not an internal error.
@pytest.mark.parametrize("text", ["Min(1, 1/0)", "Max(x, sqrt(-1))", "Min(1, log(-1))"])
def test_min_max_of_undefined_arguments_refused(text):
    refused(text, "undefined|infinite|not real")


# Regression: atan2 of an infinite argument is refused, not an internal error.
def test_atan2_of_infinite_argument_refused():
    refused("atan2(0, 1/0)", "undefined|infinite")


# --------------------------------------------------------------------------------------
# e, E, I, S, N
# --------------------------------------------------------------------------------------


def test_e_is_unknown_with_the_exp1_hint():
    refused("e", r"undeclared name 'e'.*exp\(1\)")
    refused("2*e**x", r"exp\(1\)")


def test_e_can_be_declared():
    e = sp.Symbol("e", real=True)
    assert parse("2*e", {"e": e}) == 2 * e


@pytest.mark.parametrize("name", ["E", "I", "S", "N", "Q", "O"])
def test_sympy_singleton_names_are_not_predeclared(name):
    # sympify would turn these into Euler's number, the imaginary unit, S, N(), ...
    refused(name, f"undeclared name '{name}'")


def test_E_I_S_N_are_ordinary_declared_names():
    symbols = {n: sp.Symbol(n, real=True) for n in ("E", "I", "S", "N")}
    E, I, S, N = (symbols[n] for n in ("E", "I", "S", "N"))
    value = parse("E + I*S - N**2", symbols)
    assert value == E + I * S - N**2
    assert value.free_symbols == {E, I, S, N}
    assert all(isinstance(s, sp.Symbol) for s in value.free_symbols)
    assert not value.has(sp.E)
    assert not value.has(sp.I)
    # I*I is I**2 for a Symbol I, not -1 (the imaginary unit)
    assert parse("I*I", symbols) == I**2
    assert parse("I*I", symbols) != -1
    assert parse("log(E)", symbols) == sp.log(E)
    assert parse("log(E)", symbols) != 1
