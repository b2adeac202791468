"""Safe parsing of spec expressions into sympy objects.

Spec text is never given to ``eval``, ``sympify`` or ``parse_expr`` (all of which run
Python). Instead the text is parsed by :func:`ast.parse` in ``eval`` mode, every node is
checked against a whitelist, and the sympy expression is built directly from the tree.

Work is bounded before it is done: the text length, the number of tree nodes, the
nesting depth, the size of integer literals and the estimated size of exact integer
powers (so ``9**9**9`` and ``((2**999)**999)**999`` are refused instantly).
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping

import sympy as sp

from cdyn.engine.errors import ExpressionError

#: Longest expression text accepted (characters). Hand-written expressions are far shorter;
#: the cap stops 100 kB expressions and 20,000-fold unary minus chains before parsing.
MAX_EXPRESSION_LENGTH = 10_000
#: Most AST nodes accepted in one expression (a 3,000-term sum has ~6,000).
MAX_NODES = 4_000
#: Deepest nesting accepted; a chain of the same associative operator counts once.
MAX_DEPTH = 64
#: Largest exact integer, in bits, that a literal or an exact power may produce.
MAX_INTEGER_BITS = 4_096
#: Largest |exponent| of a numeric power with a symbolic base (x**100000 is refused).
MAX_SYMBOLIC_EXPONENT = 10_000
#: Largest |numeric term| in the argument of exp: sympy rewrites exp(n*log(2)) as the exact
#: integer 2**n, and exp(3000) overflows a double anyway.
MAX_EXP_ARGUMENT = 2_000.0
#: Most terms an expression may have once expanded. cdyn expands the constraint
#: derivatives (b of A q_ddot = b) and the kinetic energy; (x1 + x2)**10000 or a 6-term sum
#: to the 60th power would never finish expanding.
MAX_EXPANDED_TERMS = 1_000
#: Exact numbers in a result must fit a double: |value| < 2**1024 (1.8e308), and a nonzero
#: value may not be below 2**-1074 (the smallest subnormal), or it would become inf or 0.
MAX_DOUBLE_BITS = 1_024
MIN_DOUBLE_BITS = 1_074

#: Whitelisted functions: name -> (sympy callable, minimum and maximum argument count).
FUNCTIONS: dict[str, tuple[object, int, int | None]] = {
    "sin": (sp.sin, 1, 1),
    "cos": (sp.cos, 1, 1),
    "tan": (sp.tan, 1, 1),
    "asin": (sp.asin, 1, 1),
    "acos": (sp.acos, 1, 1),
    "atan": (sp.atan, 1, 1),
    "atan2": (sp.atan2, 2, 2),
    "sinh": (sp.sinh, 1, 1),
    "cosh": (sp.cosh, 1, 1),
    "tanh": (sp.tanh, 1, 1),
    "asinh": (sp.asinh, 1, 1),
    "acosh": (sp.acosh, 1, 1),
    "atanh": (sp.atanh, 1, 1),
    "exp": (sp.exp, 1, 1),
    "log": (sp.log, 1, 1),
    "sqrt": (sp.sqrt, 1, 1),
    "Abs": (sp.Abs, 1, 1),
    "sign": (sp.sign, 1, 1),
    "Min": (sp.Min, 1, None),
    "Max": (sp.Max, 1, None),
}

#: Names with a fixed meaning in every expression (besides the declared ones).
CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi}

_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}

# Constructs users plausibly type, with the message that explains the refusal.
_REFUSED = {
    ast.Attribute: "attribute access is not allowed",
    ast.Subscript: "indexing is not allowed",
    ast.Lambda: "lambdas are not allowed",
    ast.ListComp: "comprehensions are not allowed",
    ast.SetComp: "comprehensions are not allowed",
    ast.DictComp: "comprehensions are not allowed",
    ast.GeneratorExp: "comprehensions are not allowed",
    ast.JoinedStr: "f-strings are not allowed",
    ast.Compare: "comparisons are not allowed",
    ast.BoolOp: "boolean operators are not allowed",
    ast.IfExp: "conditional expressions are not allowed",
    ast.NamedExpr: "assignment expressions are not allowed",
    ast.Starred: "starred arguments are not allowed",
    ast.List: "lists are not allowed in an expression",
    ast.Tuple: "tuples are not allowed in an expression",
    ast.Dict: "dicts are not allowed in an expression",
    ast.Set: "sets are not allowed in an expression",
    ast.Await: "await is not allowed",
    ast.Yield: "yield is not allowed",
}


def parse_expression(text: object, names: Mapping[str, sp.Basic]) -> sp.Expr:
    """Parse one expression of the spec language.

    Parameters
    ----------
    text : str or int or float
        The expression. Numbers are accepted as they are.
    names : mapping of str to sympy.Basic
        The declared names and the sympy object each stands for (a Symbol, or the
        expression of a definition). ``pi`` and the whitelisted functions are added.

    Returns
    -------
    sympy.Expr
        A real-valued sympy expression.

    Raises
    ------
    ExpressionError
        With a one-line message naming the refused construct.
    """
    if isinstance(text, bool):
        raise ExpressionError("expected an expression, got a boolean (quote it)")
    if isinstance(text, int | float):
        text = repr(text)
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression string, got {type(text).__name__}")
    source = text.strip()
    if not source:
        raise ExpressionError("empty expression")
    if len(source) > MAX_EXPRESSION_LENGTH:
        raise ExpressionError(
            f"expression is too long ({len(source)} characters; at most {MAX_EXPRESSION_LENGTH})"
        )
    operators = sum(source.count(op) for op in "+-*/")
    if operators > MAX_NODES // 2:
        raise ExpressionError(f"expression has too many terms ({operators} operators)")
    if "\x00" in source:
        raise ExpressionError("expression contains a NUL character")
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"invalid syntax: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError("expression is too deeply nested") from None
    _check_size(tree)
    result = _Builder(names).build(tree.body)
    return _check_result(result)


def _check_size(tree: ast.AST) -> None:
    """Refuse trees with too many nodes or too deep a nesting, without recursion."""
    count = 0
    stack: list[tuple[ast.AST, int, type | None]] = [(tree, 0, None)]
    while stack:
        node, depth, parent_op = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise ExpressionError(f"expression has too many terms (more than {MAX_NODES} nodes)")
        op = type(node.op) if isinstance(node, ast.BinOp) else None
        # a + b + c parses as ((a + b) + c): a chain of one associative operator is one level.
        same_chain = op is not None and op is parent_op and op in (ast.Add, ast.Mult, ast.Sub)
        level = depth if same_chain else depth + 1
        if level > MAX_DEPTH:
            raise ExpressionError(f"expression is too deeply nested (more than {MAX_DEPTH} levels)")
        for child in ast.iter_child_nodes(node):
            stack.append((child, level, op))


def _check_result(expr: sp.Basic) -> sp.Expr:
    if not isinstance(expr, sp.Expr):
        raise ExpressionError("expression does not evaluate to a number")
    if expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise ExpressionError("expression is undefined or infinite (division by zero?)")
    if expr.has(sp.I):
        raise ExpressionError("expression is not real-valued")
    _check_double_range(expr)
    terms = _expanded_size(expr)
    if terms > MAX_EXPANDED_TERMS:
        raise ExpressionError(f"expression is too large once expanded (about {terms:.3g} terms; "
                              f"at most {MAX_EXPANDED_TERMS}): factor it or use fewer powers "
                              "of sums")
    # Constants sympy keeps without an explicit I: asin(2), atanh(2), (-8)**(1/3).
    for sub in sp.preorder_traversal(expr):
        if isinstance(sub, sp.Expr) and sub.is_number and sub.is_extended_real is False:
            raise ExpressionError(f"expression is not real-valued ({sp.sstr(sub)} is complex)")
    return expr


def _check_double_range(expr: sp.Basic) -> None:
    """Refuse exact numbers that a double cannot hold (they would become inf or 0)."""
    for atom in expr.atoms(sp.Rational):
        if atom == 0:
            continue
        scale = abs(int(atom.p)).bit_length() - int(atom.q).bit_length()
        if scale > MAX_DOUBLE_BITS - 1:
            raise ExpressionError("number is too large (beyond the range of a double, ~1.8e308)")
        if scale < -MIN_DOUBLE_BITS:
            raise ExpressionError("number is too small (below the range of a double, ~5e-324)")


def _expanded_size(expr: sp.Basic) -> float:
    """The largest number of terms any subexpression has once ``sympy.expand`` is applied:
    sums add, products multiply, an integer power n of a k-term sum has C(n+k-1, k-1)
    terms; functions and non-integer powers are one term (their arguments are counted on
    their own). Iterative (post-order), with every distinct subexpression visited once."""
    sizes: dict[sp.Basic, float] = {}
    largest = 1.0
    stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
    while stack:
        node, ready = stack.pop()
        if node in sizes:
            continue
        if not ready and node.args:
            stack.append((node, True))
            stack.extend((arg, False) for arg in node.args if arg not in sizes)
            continue
        if node.is_Add:
            size = math.fsum(sizes[a] for a in node.args)
        elif node.is_Mul:
            size = math.prod(sizes[a] for a in node.args)
        elif node.is_Pow and node.exp.is_Integer and sizes[node.base] > 1:
            n, k = abs(int(node.exp)), sizes[node.base]
            if n > 1_000_000 or k > 1e15:
                size = math.inf
            else:  # C(n + k - 1, k - 1) multinomial terms, through lgamma (k may be large)
                size = math.exp(min(700.0, math.lgamma(n + k) - math.lgamma(k) -
                                    math.lgamma(n + 1)))
        else:
            size = 1.0
        sizes[node] = size
        largest = max(largest, size)
    return largest


def _integer_bits(value: sp.Basic) -> float:
    """Bits needed for the numerator/denominator of an exact rational, else 0."""
    if isinstance(value, sp.Rational):
        return max(abs(int(value.p)).bit_length(), abs(int(value.q)).bit_length())
    return 0.0


class _Builder:
    """Build sympy objects from a checked AST (one instance per expression)."""

    def __init__(self, names: Mapping[str, sp.Basic]):
        self.names = names
        # The node types an expression may contain, each with its builder; any other
        # type is refused (by :data:`_REFUSED`'s reason when it has one).
        self._builders = {
            ast.Constant: self._constant, ast.Name: self._name, ast.UnaryOp: self._unary_op,
            ast.BinOp: self._bin_op, ast.Call: self._call,
        }

    def build(self, node: ast.AST) -> sp.Basic:
        method = self._builders.get(type(node))
        if method is None:
            reason = _REFUSED.get(type(node))
            if reason is None:
                reason = f"'{type(node).__name__}' is not allowed in an expression"
            raise ExpressionError(reason)
        try:
            return method(node)
        except RecursionError:
            raise ExpressionError("expression is too deeply nested") from None

    # --- leaves ---------------------------------------------------------------------
    def _constant(self, node: ast.Constant) -> sp.Basic:
        value = node.value
        if isinstance(value, bool) or value is None:
            raise ExpressionError(f"'{value}' is not allowed in an expression")
        if isinstance(value, int):
            if value.bit_length() > MAX_INTEGER_BITS:
                raise ExpressionError("integer literal is too large")
            return sp.Integer(value)
        if isinstance(value, float):
            if not math.isfinite(value):
                raise ExpressionError("number is too large")
            # repr gives the shortest decimal that round-trips: 0.1 -> Rational(1, 10).
            return sp.Rational(repr(value))
        if isinstance(value, complex):
            raise ExpressionError("complex numbers are not allowed")
        if isinstance(value, str | bytes):
            raise ExpressionError("string literals are not allowed in an expression")
        raise ExpressionError(f"constant {value!r} is not allowed")

    def _name(self, node: ast.Name) -> sp.Basic:
        name = node.id
        if name in self.names:
            return self.names[name]
        if name in CONSTANTS:
            return CONSTANTS[name]
        if name in FUNCTIONS:
            raise ExpressionError(f"function '{name}' must be called with arguments")
        if name == "e":
            raise ExpressionError("undeclared name 'e' (Euler's number is written exp(1))")
        raise ExpressionError(f"undeclared name '{name}'")

    # --- operators ------------------------------------------------------------------
    def _unary_op(self, node: ast.UnaryOp) -> sp.Basic:
        if isinstance(node.op, ast.USub):
            return -self._number_or_expr(node.operand)
        if isinstance(node.op, ast.UAdd):
            return self._number_or_expr(node.operand)
        raise ExpressionError(f"operator '{_op_text(node.op)}' is not allowed")

    def _bin_op(self, node: ast.BinOp) -> sp.Basic:
        op = type(node.op)
        if op not in _BINARY:
            hint = " (use ** for powers)" if op is ast.BitXor else ""
            raise ExpressionError(f"operator '{_op_text(node.op)}' is not allowed{hint}")
        if op in (ast.Add, ast.Mult):
            # Flatten a+b+c... iteratively: long sums must not recurse once per term.
            terms = _flatten(node, op)
            values = [self._number_or_expr(term) for term in terms]
            return sp.Add(*values) if op is ast.Add else _safe_mul(values)
        left = self._number_or_expr(node.left)
        right = self._number_or_expr(node.right)
        if op is ast.Sub:
            return left - right
        if op is ast.Div:
            return left / right
        return _safe_pow(left, right)

    def _call(self, node: ast.Call) -> sp.Basic:
        if isinstance(node.func, ast.Attribute):
            raise ExpressionError("attribute access is not allowed")
        if not isinstance(node.func, ast.Name):
            raise ExpressionError("only calls of whitelisted functions are allowed")
        name = node.func.id
        if name not in FUNCTIONS:
            if name in self.names:
                raise ExpressionError(f"'{name}' is not a function")
            raise ExpressionError(f"unknown function '{name}'")
        if node.keywords:
            raise ExpressionError(f"keyword arguments are not allowed (in {name})")
        func, low, high = FUNCTIONS[name]
        count = len(node.args)
        if count < low or (high is not None and count > high):
            expected = str(low) if high == low else f"at least {low}"
            raise ExpressionError(f"{name} takes {expected} argument(s), got {count}")
        args = [self._number_or_expr(arg) for arg in node.args]
        for arg in args:
            if arg.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
                raise ExpressionError(f"argument of {name} is undefined or infinite")
            if arg.has(sp.I):
                raise ExpressionError(f"argument of {name} is not real-valued")
        if name == "exp":
            _check_exp_argument(args[0])
        try:
            return func(*args)
        except (ValueError, TypeError) as exc:  # e.g. Min of non-comparable arguments
            raise ExpressionError(f"{name}: {exc}") from None

    def _number_or_expr(self, node: ast.AST) -> sp.Basic:
        value = self.build(node)
        if not isinstance(value, sp.Expr):
            raise ExpressionError("operand is not a number or expression")
        return value


def _flatten(node: ast.BinOp, op: type) -> list[ast.AST]:
    terms: list[ast.AST] = []
    stack: list[ast.AST] = [node]
    while stack:
        item = stack.pop()
        if isinstance(item, ast.BinOp) and type(item.op) is op:
            stack.append(item.right)
            stack.append(item.left)
        else:
            terms.append(item)
    return terms


def _safe_mul(values: list[sp.Basic]) -> sp.Basic:
    bits = sum(_integer_bits(v) for v in values)
    if bits > MAX_INTEGER_BITS:
        raise ExpressionError("exact number in a product is too large")
    return sp.Mul(*values)


def _check_exp_argument(arg: sp.Expr) -> None:
    for term in sp.Add.make_args(arg):
        if term.free_symbols:
            continue
        try:
            value = abs(complex(sp.N(term, 20)))
        except (TypeError, ValueError, OverflowError):
            value = math.inf
        if value > MAX_EXP_ARGUMENT:
            raise ExpressionError(f"argument of exp is too large (|{sp.sstr(term)}| > "
                                  f"{MAX_EXP_ARGUMENT:g})")


def _safe_pow(base: sp.Basic, exponent: sp.Basic) -> sp.Basic:
    """``base**exponent`` with the size of an exact result estimated first."""
    if exponent.is_Number and not base.is_Rational:
        # sympy distributes a number over a product: (c*x)**n -> c**n * x**n.
        coeff, _ = base.as_coeff_Mul()
        bits = _integer_bits(coeff) if coeff.is_Rational else 0.0
        if bits > 1 and abs(float(exponent)) * bits > MAX_INTEGER_BITS:
            raise ExpressionError("exact power is too large (a coefficient raised to "
                                  f"{sp.sstr(exponent)} would exceed {MAX_INTEGER_BITS} bits)")
    if exponent.is_Number:
        magnitude = abs(float(exponent)) if exponent.is_finite else math.inf
        if base.is_Rational:
            bits = _integer_bits(base)
            if bits > 1 and magnitude * bits > MAX_INTEGER_BITS:
                raise ExpressionError("exact power is too large (result would exceed "
                                      f"{MAX_INTEGER_BITS} bits)")
        elif base.is_Float:
            pass  # floats are bounded by their exponent range; overflow is checked later
        elif magnitude > MAX_SYMBOLIC_EXPONENT:
            raise ExpressionError(f"exponent is too large (|exponent| > {MAX_SYMBOLIC_EXPONENT})")
    elif base.is_Rational and _integer_bits(base) > 1 and exponent.is_number:
        # A numeric but unevaluated exponent (e.g. 2**(pi*10**50)): refuse large ones.
        try:
            magnitude = abs(float(exponent))
        except (TypeError, ValueError, OverflowError):
            magnitude = math.inf
        if magnitude * _integer_bits(base) > MAX_INTEGER_BITS:
            raise ExpressionError("exact power is too large")
    return sp.Pow(base, exponent)


def _op_text(op: ast.AST) -> str:
    return {
        ast.BitXor: "^", ast.BitAnd: "&", ast.BitOr: "|", ast.LShift: "<<",
        ast.RShift: ">>", ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@",
        ast.Invert: "~", ast.Not: "not",
    }.get(type(op), type(op).__name__)
