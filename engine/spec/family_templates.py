"""Templates of indexed families: spec text written once and rendered for each index value.

A template is spec text with three additions to the expression language, each rewritten
into ordinary expression text before :mod:`cdyn.engine.spec.expressions` reads it:

- ``x[i-1]``: a member of an indexed family (``x3`` when i = 4). Subscripts are integer
  expressions of indices and integer parameters: numbers, names, ``+ - * // %`` and unary
  minus. ``x_dot[i]`` is the velocity of ``x[i]``.
- ``sum(EXPR for i in A..B)``: EXPR once for every i from A to B (both ends included),
  joined by ``+``; several ``for`` clauses nest.
- an index name outside a subscript (``i*pi/N``): its value, as a number.

A whole entry may end in ``for i in A..B`` clauses (:func:`split_clauses`). Templates are
parsed with :func:`ast.parse`; only these constructs are interpreted, everything else is
copied as written and checked by the expression parser afterwards. Nothing is executed.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass, field

import sympy as sp

from cdyn.engine.spec.expressions import MAX_EXPRESSION_LENGTH, MAX_NODES
from cdyn.engine.spec.reader import VELOCITY_SUFFIX

#: How deeply boundary values may refer to other boundary values (x[0] given by y[0]...);
#: deeper is a loop.
MAX_BOUNDARY_DEPTH = 8
#: The range operator ``..`` is read as `` |`` (same length, so offsets keep pointing into
#: the text as written): ``|`` binds more loosely than arithmetic, so ``N-1..N+1`` parses
#: as (N-1) | (N+1). A template that writes ``|`` itself is refused first.
_RANGE_OPERATOR = ast.BitOr
_SUBSCRIPT_OPERATORS = {ast.Add: int.__add__, ast.Sub: int.__sub__, ast.Mult: int.__mul__,
                        ast.FloorDiv: int.__floordiv__, ast.Mod: int.__mod__}
_FOR_RE = re.compile(r"\bfor\b")
_CLAUSE_RE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_]*)\s+in\s+(.+?)\s*$", re.DOTALL)


class TemplateError(ValueError):
    """A template that cannot be read or rendered; the caller adds field and line."""


@dataclass(frozen=True)
class Family:
    """An indexed family: ``name[i, j]`` over a box of index values.

    Attributes
    ----------
    name : str
    kind : str
        What its members are: "coordinate", "parameter", "definition" or "invariant".
    ranges : tuple of (int, int)
        Lowest and highest value of each subscript (both included).
    periodic : tuple of bool
        Whether a subscript outside its range wraps around (``x[N+1]`` is ``x[1]``).
    """

    name: str
    kind: str
    ranges: tuple[tuple[int, int], ...]
    periodic: tuple[bool, ...]

    def member(self, values: tuple[int, ...]) -> str:
        """The member's name: ``x3`` for x[3], ``z2_5`` for z[2, 5]."""
        return self.name + "_".join(str(v) for v in values)

    def locate(self, values: tuple[int, ...]) -> tuple[int, ...] | None:
        """``values`` wrapped along periodic subscripts, or None when outside the box."""
        out = []
        for v, (lo, hi), wraps in zip(values, self.ranges, self.periodic, strict=True):
            if wraps:
                v = lo + (v - lo) % (hi - lo + 1)
            if not lo <= v <= hi:
                return None
            out.append(v)
        return tuple(out)

    def describe_range(self) -> str:
        return ", ".join(f"{lo}..{hi}" for lo, hi in self.ranges)


@dataclass(frozen=True)
class BoundaryRule:
    """``x[0]: value``: what a reference outside the family's box stands for.

    ``fixed`` holds each subscript's value, or None where ``wild`` names an index that
    matches any value (and may be used in ``value``)."""

    fixed: tuple[int | None, ...]
    wild: tuple[str | None, ...]
    value: Template
    key: str

    def match(self, values: tuple[int, ...]) -> dict[str, int] | None:
        bindings = {}
        for v, f, w in zip(values, self.fixed, self.wild, strict=True):
            if f is not None and f != v:
                return None
            if w is not None:
                bindings[w] = v
        return bindings


@dataclass
class Scope:
    """What templates are rendered against.

    Attributes
    ----------
    parameters : dict of str to sympy.Expr
        Values of the spec's scalar parameters (``--set`` applied); integers may be used
        in subscripts and ranges.
    families : dict of str to Family
    boundary : dict of str to list of BoundaryRule
        By family name.
    index_parameters : set of str
        Every parameter whose value a range end or subscript was read from: the expansion
        writes its value into the entries (``N`` of ``1..N``), so each value of it is
        another model (its structure, not only its numbers, depends on it).
    boundary_used : set of str
        The keys (``boundary.x[0]``) of the boundary rules some entry's reference took.
    """

    parameters: dict[str, sp.Expr] = field(default_factory=dict)
    families: dict[str, Family] = field(default_factory=dict)
    boundary: dict[str, list[BoundaryRule]] = field(default_factory=dict)
    max_range: int = 10_000
    overridden: dict[str, str] = field(default_factory=dict)
    index_names: set[str] = field(default_factory=set)
    index_parameters: set[str] = field(default_factory=set)
    boundary_used: set[str] = field(default_factory=set)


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
    if not (isinstance(tree, ast.BinOp) and isinstance(tree.op, _RANGE_OPERATOR)):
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
            raise TemplateError(_unbound(node.id))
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


class Template:
    """One expression template, parsed once and rendered for many index values.

    Parameters
    ----------
    text : str
    indices : set of str
        Names that are indices here (declared ones and those bound by ``for`` clauses);
        other names are copied as written.
    scope : Scope
        For the families that subscripts refer to.

    Attributes
    ----------
    free : frozenset of str
        Indices the template needs bound (those not bound by its own sums).
    """

    def __init__(self, text: str, indices: set[str], scope: Scope):
        self.text = text
        tree = parse_tree(text)
        self._raw = text.replace("..", " |").strip().encode("utf-8")
        offsets = [0]
        for line in self._raw.split(b"\n"):
            offsets.append(offsets[-1] + len(line) + 1)
        self._offsets = offsets
        self.pieces: list[tuple[int, int, object]] = []
        free: set[str] = set()
        stack: list[ast.AST] = [tree]
        while stack:
            node = stack.pop()
            piece = self._special(node, indices, scope)
            if piece is None:
                stack.extend(ast.iter_child_nodes(node))
                continue
            self.pieces.append((*self._span(node), piece))
            free |= piece.free
        self.pieces.sort(key=lambda p: p[0])
        self.free = frozenset(free)

    def _span(self, node: ast.AST) -> tuple[int, int]:
        return (self._offsets[node.lineno - 1] + node.col_offset,
                self._offsets[node.end_lineno - 1] + node.end_col_offset)

    def _special(self, node: ast.AST, indices: set[str], scope: Scope):
        """The piece ``node`` is rewritten into, or None for an ordinary node."""
        if isinstance(node, ast.Subscript):
            return Member(node, indices, scope)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                node.func.id == "sum":
            return _Sum(node, self, indices, scope)
        if isinstance(node, ast.Name) and node.id in indices:
            return IndexValue(node.id)
        if isinstance(node, ast.BinOp) and isinstance(node.op, _RANGE_OPERATOR):
            raise TemplateError("a range A..B may only follow 'in' (in a for clause or sum)")
        if isinstance(node, ast.GeneratorExp | ast.ListComp):
            raise TemplateError("'for' clauses belong at the end of an entry or inside sum()")
        return None

    def segment(self, node: ast.AST) -> str:
        start, end = self._span(node)
        return self._raw[start:end].decode("utf-8").replace(" |", "..")

    def is_one_member(self) -> bool:
        """Whether the whole text is one family member (``x[i+1]``), as a key must be."""
        return len(self.pieces) == 1 and isinstance(self.pieces[0][2], Member) and \
            self.pieces[0][:2] == (0, len(self._raw))

    def render(self, bindings: dict[str, int], scope: Scope, depth: int = 0) -> str:
        """The expression text for these index values."""
        out, at = [], 0
        for start, end, piece in self.pieces:
            out.append(self._raw[at:start].decode("utf-8"))
            out.append(piece.render(bindings, scope, depth))
            at = end
        out.append(self._raw[at:].decode("utf-8"))
        return "".join(out)


def _unbound(name: str) -> str:
    return (f"index '{name}' is not bound here: use it in a per-index entry, or inside "
            f"sum(... for {name} in A..B)")


class IndexValue:
    def __init__(self, name: str):
        self.name = name
        self.free = frozenset({name})

    def render(self, bindings: dict[str, int], scope: Scope, depth: int) -> str:
        if self.name not in bindings:
            raise TemplateError(_unbound(self.name))
        value = bindings[self.name]
        return str(value) if value >= 0 else f"({value})"


class Member:
    """``x[i-1]``: a family member's name, or the boundary value standing for it."""

    def __init__(self, node: ast.Subscript, indices: set[str], scope: Scope):
        if not isinstance(node.value, ast.Name):
            raise TemplateError(f"only family names may be subscripted, got "
                                f"'{ast.unparse(node)}'")
        name, self.velocity = node.value.id, False
        base = name[:-len(VELOCITY_SUFFIX)]
        if name not in scope.families and name.endswith(VELOCITY_SUFFIX) and \
                base in scope.families and scope.families[base].kind == "coordinate":
            name, self.velocity = base, True
        if name not in scope.families:
            raise TemplateError(f"'{name}' is not an indexed family (declare {name}[i] under "
                                "coordinates, parameters, definitions or invariants)")
        self.family = scope.families[name]
        subscripts = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        if any(isinstance(s, ast.Slice) for s in subscripts):
            raise TemplateError(f"slices are not allowed: '{ast.unparse(node)}'")
        if len(subscripts) != len(self.family.ranges):
            raise TemplateError(f"{name} has {len(self.family.ranges)} subscript(s), got "
                                f"{len(subscripts)} in '{ast.unparse(node)}'")
        self.subscripts = subscripts
        self.free = frozenset(set().union(*map(names_in, subscripts)) & indices)

    def render(self, bindings: dict[str, int], scope: Scope, depth: int) -> str:
        values = tuple(integer(s, bindings, scope) for s in self.subscripts)
        shown = f"{self.family.name}[{', '.join(map(str, values))}]"
        located = self.family.locate(values)
        if located is not None:
            suffix = VELOCITY_SUFFIX if self.velocity else ""
            return self.family.member(located) + suffix
        for rule in scope.boundary.get(self.family.name, ()):
            wild = rule.match(values)
            if wild is None:
                continue
            if self.velocity:
                raise TemplateError(f"{shown} is a boundary value: it has no velocity "
                                    f"{self.family.name}_dot[...]; write the velocity "
                                    "of the boundary value itself")
            if depth >= MAX_BOUNDARY_DEPTH:
                raise TemplateError(f"boundary values refer to each other in a loop "
                                    f"({rule.key})")
            scope.boundary_used.add(rule.key)
            return f"({rule.value.render(wild, scope, depth + 1)})"
        raise TemplateError(f"{shown} is outside the range of {self.family.name} "
                            f"({self.family.describe_range()}) and the boundary section "
                            "gives no value for it")


class _Sum:
    """``sum(EXPR for i in A..B)``: EXPR for each i, joined by +."""

    def __init__(self, node: ast.Call, outer: Template, indices: set[str], scope: Scope):
        if node.keywords or len(node.args) != 1 or not isinstance(node.args[0],
                                                                  ast.GeneratorExp):
            raise TemplateError("write a sum as sum(EXPR for i in A..B)")
        generator = node.args[0]
        self.loops = []
        bound = set(indices)
        free: set[str] = set()
        for clause in generator.generators:
            if clause.ifs or clause.is_async or not isinstance(clause.target, ast.Name):
                raise TemplateError("a sum's clause is 'for NAME in A..B' (no 'if')")
            if not (isinstance(clause.iter, ast.BinOp) and
                    isinstance(clause.iter.op, _RANGE_OPERATOR)):
                raise TemplateError(f"expected a range A..B after 'in', got "
                                    f"'{outer.segment(clause.iter)}'")
            name = clause.target.id
            if name in scope.parameters:
                raise TemplateError(f"the sum's index '{name}' is a parameter's name")
            ends = (clause.iter.left, clause.iter.right)
            free |= (names_in(clause.iter) & bound) - {loop[0] for loop in self.loops}
            self.loops.append((name, ends))
            bound.add(name)
        self.body = Template(outer.segment(generator.elt), bound, scope)
        self.free = frozenset(free | (self.body.free - {n for n, _ in self.loops}))

    def render(self, bindings: dict[str, int], scope: Scope, depth: int) -> str:
        terms: list[str] = []
        self._terms(0, dict(bindings), scope, depth, terms)
        return "(" + " + ".join(f"({t})" for t in terms) + ")" if terms else "0"

    def _terms(self, k: int, bindings: dict[str, int], scope: Scope, depth: int,
               out: list[str]) -> None:
        if k == len(self.loops):
            out.append(self.body.render(bindings, scope, depth))
            return
        name, ends = self.loops[k]
        for value in integer_range(ends, bindings, scope):
            bindings[name] = value
            self._terms(k + 1, bindings, scope, depth, out)
        bindings.pop(name, None)
