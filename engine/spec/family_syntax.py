"""The syntax of family templates: ``for`` clauses, comma items, ranges ``A..B`` and
integer subscripts, read with :func:`ast.parse` (nothing is executed) for
:mod:`.family_templates`.
"""

from __future__ import annotations

import ast
import re
from typing import TYPE_CHECKING

import sympy as sp

from cdyn.engine.spec.expressions import MAX_EXPRESSION_LENGTH, MAX_NODES

if TYPE_CHECKING:
    from cdyn.engine.spec.family_templates import Scope

#: The range operator ``..`` is read as `` |`` (same length, so offsets keep pointing into
#: the text as written): ``|`` binds more loosely than arithmetic, so ``N-1..N+1`` parses
#: as (N-1) | (N+1). A template that writes ``|`` itself is refused first.
RANGE_OPERATOR = ast.BitOr
_SUBSCRIPT_OPERATORS = {ast.Add: int.__add__, ast.Sub: int.__sub__, ast.Mult: int.__mul__,
                        ast.FloorDiv: int.__floordiv__, ast.Mod: int.__mod__}
_FOR_RE = re.compile(r"\bfor\b")
_CLAUSE_RE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_]*)\s+in\s+(.+?)\s*$", re.DOTALL)


class TemplateError(ValueError):
    """A template that cannot be read or rendered; the caller adds field and line."""


def split_clauses(text: str) -> tuple[str, list[tuple[str, str]]]:
    """Split ``BODY for i in A..B for j in C..D`` into the body and (name, range) pairs.

    Only a ``for`` outside brackets ends the body (the one of a ``sum`` is its own).
    """
    depth, cuts = 0, []
    opening, closing = "([{", ")]}"
    positions = {m.start() for m in _FOR_RE.finditer(text)}
    for k, ch in enumerate(text):
        if ch in opening:
            depth += 1
        elif ch in closing:
            depth -= 1
        elif depth == 0 and k in positions:
            cuts.append(k)
    if not cuts:
        return text, []
    clauses = []
    for start, end in zip(cuts, cuts[1:] + [len(text)], strict=True):
        clause = text[start + 3:end]
        match = _CLAUSE_RE.match(clause)
        if match is None or " if " in f" {clause} ":
            raise TemplateError(f"expected 'for NAME in A..B', got 'for{clause.rstrip()}'")
        clauses.append((match.group(1), match.group(2)))
    return text[:cuts[0]].strip(), clauses


def split_items(body: str) -> list[str]:
    """The comma-separated items of ``body`` (commas inside brackets do not count)."""
    depth, start, items = 0, 0, []
    for k, ch in enumerate(body):
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append(body[start:k].strip())
            start = k + 1
    items.append(body[start:].strip())
    return items


def parse_tree(text: str) -> ast.expr:
    """The AST of one template's text (``..`` read as the range operator), size-checked."""
    if "|" in text:
        raise TemplateError("'|' is not allowed")
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise TemplateError(f"template is too long ({len(text)} characters; at most "
                            f"{MAX_EXPRESSION_LENGTH})")
    if sum(text.count(op) for op in "+-*/") > MAX_NODES // 2:
        raise TemplateError("template has too many terms")
    try:
        tree = ast.parse(text.replace("..", " |").strip(), mode="eval").body
    except SyntaxError as exc:
        raise TemplateError(f"invalid syntax: {exc.msg}") from None
    except (RecursionError, MemoryError):
        raise TemplateError("template is too deeply nested") from None
    if sum(1 for _ in ast.walk(tree)) > MAX_NODES:
        raise TemplateError(f"template has too many terms (more than {MAX_NODES} nodes)")
    return tree


def parse_range(text: str) -> tuple[ast.expr, ast.expr]:
    """The two ends of ``A..B``, as integer-expression trees."""
    tree = parse_tree(text)
    if not (isinstance(tree, ast.BinOp) and isinstance(tree.op, RANGE_OPERATOR)):
        raise TemplateError(f"expected a range A..B, got '{text.strip()}'")
    return tree.left, tree.right


def integer(node: ast.expr, bindings: dict[str, int], scope: Scope) -> int:
    """The value of a subscript or range end: numbers, indices, integer parameters,
    ``+ - * // %`` and unary minus."""
    try:
        return _integer(node, bindings, scope)
    except RecursionError:
        raise TemplateError("subscript is too deeply nested") from None


def _integer(node: ast.expr, bindings: dict[str, int], scope: Scope) -> int:
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return node.value
    if isinstance(node, ast.Name):
        if node.id in bindings:
            return bindings[node.id]
        value = scope.parameters.get(node.id)
        if value is None and node.id in scope.index_names:
            raise TemplateError(unbound(node.id))
        if value is None and node.id in scope.overridden:
            raise TemplateError(f"parameter {node.id} has no valid value")
        if value is None:
            raise TemplateError(f"unknown index '{node.id}' (declare it under indices, or "
                                f"bind it with 'for {node.id} in A..B')")
        if not value.is_Integer:
            given = scope.overridden.get(node.id)
            origin = f" (--set {node.id}={given})" if given is not None else ""
            raise TemplateError(f"parameter {node.id} must be an integer to be used as an "
                                f"index bound or subscript, got {sp.sstr(value)}{origin}")
        scope.index_parameters.add(node.id)
        return int(value)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        value = _integer(node.operand, bindings, scope)
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.BinOp) and type(node.op) in _SUBSCRIPT_OPERATORS:
        left = _integer(node.left, bindings, scope)
        right = _integer(node.right, bindings, scope)
        if isinstance(node.op, ast.FloorDiv | ast.Mod) and right == 0:
            raise TemplateError("division by zero in a subscript")
        return _SUBSCRIPT_OPERATORS[type(node.op)](left, right)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
        raise TemplateError("subscripts are integers: use // for integer division")
    raise TemplateError(f"a subscript may only use integers, indices, integer parameters "
                        f"and + - * // %, got '{ast.unparse(node)}'")


def integer_range(ends: tuple[ast.expr, ast.expr], bindings: dict[str, int],
                  scope: Scope) -> range:
    """The values A..B (empty when B < A), refused beyond ``scope.max_range`` values."""
    lo, hi = (integer(e, bindings, scope) for e in ends)
    if hi - lo + 1 > scope.max_range:
        raise TemplateError(f"range {lo}..{hi} has {hi - lo + 1} values (at most "
                            f"{scope.max_range})")
    return range(lo, hi + 1)


def names_in(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def unbound(name: str) -> str:
    return (f"index '{name}' is not bound here: use it in a per-index entry, or inside "
            f"sum(... for {name} in A..B)")


def box(ranges: tuple[tuple[int, int], ...]):
    """Every subscript tuple of a box, the first subscript slowest."""
    if not ranges:
        yield ()
        return
    (lo, hi), rest = ranges[0], ranges[1:]
    for v in range(lo, hi + 1):
        for tail in box(rest):
            yield (v, *tail)

