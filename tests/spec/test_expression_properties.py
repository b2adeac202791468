"""Property tests of the safe expression parser (cdyn.engine.spec.expressions).

Random expressions of the safe subset parse to the value sympy builds from the same tree;
random junk of tokens (and hostile text in a spec) gives only cdyn's own errors, fast.
The example-based rules are in test_expressions.py.
"""

from __future__ import annotations

import json

import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from cdyn.cli.main import app
from cdyn.engine.errors import ExpressionError
from cdyn.engine.spec.expressions import parse_expression
from tests.spec.helpers import parse, t, x, y

# Functions of the safe subset, with the sympy callable that builds the expected value.
# Min, Max and atan2 are included, but examples where sympy itself refuses the trusted
# arguments (non-comparable values) are rejected.
SAFE_UNARY = {
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "atan": sp.atan, "sinh": sp.sinh,
    "cosh": sp.cosh, "tanh": sp.tanh, "asinh": sp.asinh, "exp": sp.exp, "log": sp.log,
    "sqrt": sp.sqrt, "Abs": sp.Abs, "sign": sp.sign,
}
SAFE_MULTI = {"Min": sp.Min, "Max": sp.Max, "atan2": sp.atan2}
PROPERTY_NAMES = {"x": x, "y": y, "t": t}


class Rejected(Exception):
    """The trusted sympy evaluation itself failed: not a property of the parser."""


def _big(value: sp.Basic) -> int:
    if isinstance(value, sp.Rational):
        return max(abs(int(value.p)).bit_length(), abs(int(value.q)).bit_length())
    return 0


def _max_bits(value: sp.Basic) -> int:
    return max((_big(a) for a in sp.preorder_traversal(value)), default=0)


class Tree:
    """An expression tree: its text, and a function building the expected sympy value."""

    def __init__(self, text: str, build):
        self.text = text
        self.build = build

    def __repr__(self) -> str:
        return self.text


def _leaf_number(n: int) -> Tree:
    return Tree(str(n), lambda: sp.Integer(n))


def _leaf_decimal(text: str) -> Tree:
    # The value of a decimal literal is the exact rational it denotes.
    return Tree(text, lambda: sp.Rational(text))


def _leaf_name(name: str) -> Tree:
    return Tree(name, lambda: PROPERTY_NAMES[name] if name != "pi" else sp.pi)


def _binary(op: str, a: Tree, b: Tree) -> Tree:
    ops = {"+": lambda u, v: u + v, "-": lambda u, v: u - v, "*": lambda u, v: u * v,
           "/": lambda u, v: u / v}
    return Tree(f"({a.text}) {op} ({b.text})", lambda: ops[op](a.build(), b.build()))


def _power(a: Tree, exponent: Tree) -> Tree:
    return Tree(f"({a.text})**({exponent.text})",
                lambda: sp.Pow(a.build(), exponent.build()))


def _unary(op: str, a: Tree) -> Tree:
    return Tree(f"{op}({a.text})", (lambda: -a.build()) if op == "-" else a.build)


def _call(name: str, args: list[Tree]) -> Tree:
    func = SAFE_UNARY.get(name) or SAFE_MULTI[name]

    def build():
        values = [arg.build() for arg in args]
        if any(v.has(sp.I, sp.zoo, sp.nan, sp.oo, -sp.oo) for v in values):
            # The parser refuses a non-real or undefined argument before calling (tested in
            # test_expressions.py); sympy might return a real value for it (atan2(0, I)).
            raise Rejected("non-real or undefined argument")
        if name == "exp" and values[0].has(sp.log) and _max_bits(values[0]) > 12:
            # exp(log(2)*N) makes sympy compute 2**N; the parser refuses a big N (tested in
            # test_expressions.py), so the trusted evaluation would hang.
            raise Rejected("exp of a big multiple of a log")
        try:
            return func(*values)
        except (ValueError, TypeError) as exc:  # sympy refuses the trusted input
            raise Rejected(str(exc)) from None

    return Tree(f"{name}({', '.join(arg.text for arg in args)})", build)


safe_leaves = st.one_of(
    st.integers(0, 9).map(_leaf_number),
    st.sampled_from(["0.5", "1.5", "2.25", "0.1", "3e-2", "1e1"]).map(_leaf_decimal),
    st.sampled_from(["x", "y", "t", "pi"]).map(_leaf_name),
)
small_exponents = st.one_of(
    st.sampled_from([0, 1, 2, 3]).map(_leaf_number),
    st.sampled_from(["0.5", "1.5"]).map(_leaf_decimal),
    st.sampled_from(["x", "y"]).map(_leaf_name),
    st.sampled_from([1, 2, 3]).map(lambda n: _unary("-", _leaf_number(n))),
)


def _extend_safe(children):
    return st.one_of(
        st.tuples(st.sampled_from("+-*/"), children, children).map(lambda a: _binary(*a)),
        st.tuples(children, small_exponents).map(lambda a: _power(*a)),
        st.tuples(st.sampled_from("-+"), children).map(lambda a: _unary(*a)),
        st.tuples(st.sampled_from(sorted(SAFE_UNARY)), children).map(
            lambda a: _call(a[0], [a[1]])),
        st.tuples(st.sampled_from(["Min", "Max"]), st.lists(children, min_size=1,
                                                            max_size=3)).map(
            lambda a: _call(*a)),
        st.tuples(children, children).map(lambda a: _call("atan2", list(a))),
    )


safe_trees = st.recursive(safe_leaves, _extend_safe, max_leaves=14)


def _expected(tree: Tree):
    """The trusted value of a safe tree; examples sympy itself refuses are rejected."""
    try:
        return tree.build()
    except Rejected:
        assume(False)


@settings(max_examples=200, deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(safe_trees)
def test_property_safe_trees_equal_sympy_evaluation(tree):
    value = _expected(tree)
    # Keep exact numbers far below the parser's size bounds, so that only the rules about
    # the result apply here (the bounds are tested in test_expressions.py).
    assume(_max_bits(value) < 300)
    undefined = value.has(sp.zoo, sp.nan, sp.oo, -sp.oo)
    non_real = value.has(sp.I)
    if undefined or non_real:
        with pytest.raises(ExpressionError,
                           match="undefined or infinite" if undefined else "not real-valued"):
            parse_expression(tree.text, PROPERTY_NAMES)
    else:
        result = parse_expression(tree.text, PROPERTY_NAMES)
        # The parser builds a+b+c and a*b*c as one Add/Mul, while the binary evaluation
        # may distribute a number first (x*(2*(1+x)) is x*(2*x + 2)): equal as values.
        assert result == value or sp.expand(result - value) == 0 or \
            sp.simplify(result - value) == 0, (tree.text, result, value)


JUNK_TOKENS = [
    "^", "%", "//", "==", "<", "[", "]", ".", ",", ":", "'a'", '"s"', "lambda", "__import__",
    "eval", "exec", "open", "factorial", "e", "foo", "1j", "if", "else", "not", "and", "or",
    "@", "{", "}", "=", ";", "#", "\\", "\n", "*", "**", "(", ")", "-", "+", "/", "1e999",
    "0x10", "10**100", "9**9**9", "x.real", "__class__", "f'{x}'", "True", "None", "...",
    "x_dot", "sin", "(x=1)", "0", "1/0", "sqrt(-1)", "\t", "\x00", "'", "$", "?", "!",
    "é", "٣", "∞",
]
# Min, Max and atan2 are left out of the junk grammar (their refusals of undefined
# arguments such as Min(0, 1/0) have their own tests in test_expressions.py); the
# safe-tree property covers them on valid arguments. log is left out too: exp(log(2)*10**100)
# is refused by its own test there.
JUNK_FUNCTIONS = sorted(set(SAFE_UNARY) - {"log"}) + ["acos", "asin", "acosh", "atanh", "eval",
                                                     "foo", "x"]


def _junk_call(name: str, args: list[str], keyword: bool) -> str:
    inner = ", ".join(args)
    if keyword:
        inner = f"{inner}, k=1" if inner else "k=1"
    return f"{name}({inner})"


junk_leaves = st.one_of(
    st.integers(-10**6, 10**6).map(str),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.sampled_from(["x", "y", "t", "pi", "w", "e", "E", "I", "__import__", "x_dot"]),
    st.sampled_from(JUNK_TOKENS),
)


def _extend_junk(children):
    return st.one_of(
        st.tuples(children, st.sampled_from(["+", "-", "*", "/", "**", "^", "%", "//", "<",
                                            "==", " and ", ".", "@", "", " "]),
                  children).map(lambda a: f"({a[0]}){a[1]}({a[2]})"),
        st.tuples(st.sampled_from(["-", "+", "~", "not ", "--", ""]), children).map(
            lambda a: f"{a[0]}({a[1]})"),
        st.tuples(st.sampled_from(JUNK_FUNCTIONS), st.lists(children, max_size=3),
                  st.booleans()).map(lambda a: _junk_call(*a)),
        st.tuples(children, st.sampled_from(JUNK_TOKENS), children).map(
            lambda a: f"{a[0]} {a[1]} {a[2]}"),
        st.tuples(children, children).map(lambda a: f"{a[0]}[{a[1]}]"),
    )


junk_trees = st.one_of(
    st.recursive(junk_leaves, _extend_junk, max_leaves=12),
    st.lists(st.one_of(junk_leaves, st.sampled_from(JUNK_TOKENS)), max_size=20).map(" ".join),
)


@settings(max_examples=200, deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(junk_trees)
def test_property_parse_or_expression_error(text):
    try:
        value = parse_expression(text, PROPERTY_NAMES)
    except ExpressionError:
        return
    # Anything accepted is a finite, real-valued sympy expression in the declared names.
    assert isinstance(value, sp.Expr)
    assert not value.has(sp.zoo, sp.nan, sp.oo, -sp.oo, sp.I)
    assert value.free_symbols <= {x, y, t}


# --------------------------------------------------------------------------------------
# Nothing in a spec is ever executed: hostile strings leave no marker file.
# --------------------------------------------------------------------------------------


def hostile_strings(marker: str) -> list[str]:
    m = marker
    return [
        f"__import__('os').system('touch {m}')",
        f"__import__('os').system(\"touch {m}\")",
        "().__class__.__bases__[0].__subclasses__()",
        "().__class__.__mro__[-1].__subclasses__()",
        f"open('{m}', 'w')",
        f"open('{m}', 'w').write('x')",
        f"eval(\"open('{m}', 'w')\")",
        f"exec(\"open('{m}', 'w')\")",
        f"exec('import os; os.system(\"touch {m}\")')",
        f"(lambda: open('{m}', 'w'))()",
        f"[open('{m}', 'w') for _ in (1,)]",
        f"f\"{{open('{m}', 'w')}}\"",
        f"__builtins__['open']('{m}', 'w')",
        f"__builtins__.open('{m}', 'w')",
        f"getattr(__import__('os'), 'system')('touch {m}')",
        f"sin.__globals__['__builtins__']['open']('{m}', 'w')",
        f"x.__class__.__init__.__globals__['__builtins__']['open']('{m}', 'w')",
        f"compile(\"open('{m}', 'w')\", 'f', 'exec')",
        f"os.system('touch {m}')",
        f"import os; os.system('touch {m}')",
        f"x\n__import__('os').system('touch {m}')",
        f"x; open('{m}', 'w')",
        f"(u := open('{m}', 'w'))",
        f"sympify(\"open('{m}', 'w')\")",
        f"Symbol('x').__class__.__new__(open('{m}', 'w'))",
        f"x if open('{m}', 'w') else 1",
        f"Max(*[open('{m}', 'w')])",
        f"sin(x=open('{m}', 'w'))",
    ]


def test_hostile_strings_refused_by_parser(tmp_path):
    marker = tmp_path / "MARKER"
    for text in hostile_strings(str(marker)):
        with pytest.raises(ExpressionError):
            parse(text)
        assert not marker.exists(), text
    assert not marker.exists()


def _spec_variants(hostile: str) -> list[str]:
    """Specs embedding one hostile string as each kind of expression and as key names."""
    q = json.dumps(hostile)  # a JSON string is a valid YAML double-quoted scalar
    return [
        f"coordinates: [x, y]\nforces: [{q}, 0]\n",
        f"coordinates: [x, y]\nforces: {{x: {q}}}\n",
        f"coordinates: [x, y]\nparameters:\n  k: {q}\n",
        f"coordinates: [x, y]\ndefinitions:\n  r: {q}\n",
        f"coordinates: [x, y]\npotential: {q}\n",
        f"coordinates: [x, y]\nmass: [{q}, 1]\n",
        f"coordinates: [x, y]\nconstraints:\n  holonomic: [{q}]\n",
        f"coordinates: [x, y]\nconstraints:\n  nonholonomic: [{q}]\n",
        f"coordinates: [x, y]\ninvariants:\n  H: {q}\n",
        f"coordinates: [x, y]\ninitial:\n  q: {{x: {q}}}\n",
        f"coordinates: [x, y]\nequilibria:\n  bounds: {{x: [{q}, 1]}}\n",
        # as key names
        f"coordinates: [x, y]\nparameters:\n  {q}: 1\n",
        f"coordinates: [x, y]\ndefinitions:\n  {q}: x\n",
        f"coordinates: [x, y]\ninvariants:\n  {q}: x\n",
        f"coordinates: [x, y]\nforces:\n  {q}: x\n",
        f"coordinates: [x, y]\ninitial:\n  q: {{{q}: 1}}\n",
        f"coordinates: [x, y]\n{q}: 1\n",
        f"coordinates: [{q}]\n",
    ]


def test_hostile_strings_in_specs_given_to_cdyn_check(tmp_path):
    marker = tmp_path / "MARKER"
    runner = CliRunner()
    spec_path = tmp_path / "hostile.yaml"
    count = 0
    for hostile in hostile_strings(str(marker)):
        for text in _spec_variants(hostile):
            spec_path.write_text(text, encoding="utf-8")
            result = runner.invoke(app, ["check", str(spec_path)])
            assert result.exit_code == 2, (text, result.output)
            assert "internal error" not in result.output, text
            assert "Traceback" not in result.output, text
            assert not marker.exists(), text
            count += 1
        # and as a --set value
        spec_path.write_text("coordinates: [x]\nparameters: {k: 1}\n", encoding="utf-8")
        result = runner.invoke(app, ["check", str(spec_path), "--set", f"k={hostile}"])
        assert result.exit_code == 2, (hostile, result.output)
        assert not marker.exists(), hostile
    assert count > 400
    assert not marker.exists()


def test_python_tags_in_specs_are_not_constructed(tmp_path):
    marker = tmp_path / "MARKER"
    runner = CliRunner()
    spec_path = tmp_path / "tagged.yaml"
    for text in [
        f"coordinates: [x]\nforces: [!!python/object/apply:os.system [\"touch {marker}\"]]\n",
        f"coordinates: [x]\nname: !!python/object/apply:os.system [\"touch {marker}\"]\n",
        f"!!python/object/apply:os.system [\"touch {marker}\"]\n",
        f"coordinates: [x]\nforces: [!!python/object/new:os.system [\"touch {marker}\"]]\n",
        "coordinates: [x]\nforces: [!!python/name:os.system '']\n",
        f"coordinates: [x]\n? !!python/object/apply:os.system [\"touch {marker}\"]\n: 1\n",
    ]:
        spec_path.write_text(text, encoding="utf-8")
        result = runner.invoke(app, ["check", str(spec_path)])
        assert result.exit_code == 2, (text, result.output)
        assert "tags are not allowed" in result.output, text
        assert not marker.exists(), text
