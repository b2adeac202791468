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

from cdyn.engine.spec.expressions import MAX_EXPRESSION_LENGTH
from cdyn.engine.spec.family_syntax import (
    RANGE_OPERATOR,
    TemplateError,
    box,
    integer,
    integer_range,
    names_in,
    parse_range,
    parse_tree,
    split_clauses,
    split_items,
    unbound,
)
from cdyn.engine.spec.family_velocity import velocity_text
from cdyn.engine.spec.reader import VELOCITY_SUFFIX

#: The subscripts of a family member written out: ``3`` of x3, ``2_5`` of z2_5.
_MEMBER_TAIL_RE = re.compile(r"^\d+(_\d+)*$")

__all__ = ["BoundaryEcho", "BoundaryRule", "Family", "Scope", "Template", "TemplateError",
           "box", "integer", "integer_range", "names_in", "parse_range", "parse_tree",
           "split_clauses", "split_items"]

#: How deeply boundary values may refer to other boundary values (x[0] given by y[0]...);
#: deeper is a loop.
MAX_BOUNDARY_DEPTH = 8
#: Longest text one template may render into. A rendered template is one expression (its
#: sums' terms and the boundary values it reaches written out), which the expression
#: parser refuses beyond this length anyway: rendering stops as soon as it passes it, so a
#: sum over 10,000 x 10,000 values or boundary values that name each other ten times
#: seven deep cost at most this many characters instead of gigabytes.
MAX_RENDERED_LENGTH = MAX_EXPRESSION_LENGTH
#: Shortest text of one more term of a sum: ``(0)`` and the `` + `` joining it.
_SHORTEST_TERM = len("(0) + ")
#: Most terms a sum may have: more never fit in :data:`MAX_RENDERED_LENGTH` characters,
#: so a sum whose ranges give more (the product of its clauses' lengths, known before any
#: term is written) is refused before it is expanded.
MAX_SUM_TERMS = MAX_RENDERED_LENGTH // _SHORTEST_TERM
#: Most index combinations one sum may visit, terms or not (``for k in 1..0`` inside two
#: clauses of 10,000 values gives no term after 10^8 visits).
MAX_SUM_VISITS = 100_000
class BoundaryEcho(TemplateError):
    """A reference that no boundary entry gives, to a family whose boundary entry was
    refused: most likely the refused entry, so not reported again."""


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
    #: The names the spec declares outside families, by kind ("coordinate", ...): an index
    #: may not take one (``for x in 1..3`` would replace the coordinate x by 1, 2, 3), nor
    #: may a boundary value stand for one (``x[0]`` beside a coordinate ``x0``).
    reserved: dict[str, str] = field(default_factory=dict)
    #: The families one of whose `boundary` entries was refused: a reference outside
    #: their range is then no new problem (:class:`BoundaryEcho`).
    refused_boundary: set[str] = field(default_factory=set)

    def kind_of(self, name: str) -> str | None:
        """What ``name`` is: "coordinate", "velocity", "definition", "parameter",
        "invariant" (declared, or a family member written out), or None."""
        if name in self.reserved:
            return self.reserved[name]
        if name.endswith(VELOCITY_SUFFIX) and \
                self.kind_of(name[:-len(VELOCITY_SUFFIX)]) == "coordinate":
            return "velocity"
        for family in self.families.values():
            tail = name[len(family.name):]
            if name.startswith(family.name) and _MEMBER_TAIL_RE.match(tail):
                values = tuple(int(v) for v in tail.split("_"))
                if len(values) == len(family.ranges) and family.locate(values) == values:
                    return family.kind
        return "parameter" if name in self.parameters else None

    def index_name_problem(self, name: str) -> str | None:
        """Why ``name`` may not be an index (it names a parameter, coordinate, ...)."""
        kind = "parameter" if name in self.parameters else self.kind_of(name)
        if kind is None and name in self.families:
            kind = f"{self.families[name].kind} family"
        return f"'{name}' is a {kind}'s name" if kind else None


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
        if isinstance(node, ast.BinOp) and isinstance(node.op, RANGE_OPERATOR):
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
        """The expression text for these index values.

        Raises
        ------
        TemplateError
            As soon as the text passes :data:`MAX_RENDERED_LENGTH` characters.
        """
        out, at, length = [], 0, 0
        for start, end, piece in self.pieces:
            out.append(self._raw[at:start].decode("utf-8"))
            out.append(piece.render(bindings, scope, depth))
            length += len(out[-2]) + len(out[-1])
            if length > MAX_RENDERED_LENGTH:
                raise TemplateError(too_long(length))
            at = end
        out.append(self._raw[at:].decode("utf-8"))
        return "".join(out)


def too_long(length: int) -> str:
    """Why a rendering was stopped at ``length`` characters."""
    return (f"expands to more than {MAX_RENDERED_LENGTH} characters (stopped at {length}; "
            f"an expression has at most {MAX_EXPRESSION_LENGTH}): write per-index entries, "
            "or use fewer terms")


class IndexValue:
    def __init__(self, name: str):
        self.name = name
        self.free = frozenset({name})

    def render(self, bindings: dict[str, int], scope: Scope, depth: int) -> str:
        if self.name not in bindings:
            raise TemplateError(unbound(self.name))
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
            if depth >= MAX_BOUNDARY_DEPTH:
                raise TemplateError(f"boundary values refer to each other in a loop "
                                    f"({rule.key})")
            clash = scope.reserved.get(self.family.member(values)) if min(values) >= 0 \
                else None
            if clash:
                raise TemplateError(f"{shown} would take the value of {rule.key}, but "
                                    f"'{self.family.member(values)}' is a {clash}: rename "
                                    "one of them")
            scope.boundary_used.add(rule.key)
            value = rule.value.render(wild, scope, depth + 1)
            if self.velocity:  # the boundary value's total time derivative
                subscripts = ", ".join(map(str, values))
                value = velocity_text(value, f"{self.family.name}{VELOCITY_SUFFIX}"
                                      f"[{subscripts}]", scope.kind_of)
            return f"({value})"
        if self.family.name in scope.refused_boundary:
            raise BoundaryEcho(f"{shown}: the boundary entries of {self.family.name} have a "
                               "refused entry")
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
                    isinstance(clause.iter.op, RANGE_OPERATOR)):
                raise TemplateError(f"expected a range A..B after 'in', got "
                                    f"'{outer.segment(clause.iter)}'")
            name = clause.target.id
            problem = scope.index_name_problem(name)
            if problem:
                raise TemplateError(f"the sum's index {problem} (an index would replace "
                                    "it by numbers): choose another index name")
            ends = (clause.iter.left, clause.iter.right)
            free |= (names_in(clause.iter) & bound) - {loop[0] for loop in self.loops}
            self.loops.append((name, ends))
            bound.add(name)
        self.body = Template(outer.segment(generator.elt), bound, scope)
        self.free = frozenset(free | (self.body.free - {n for n, _ in self.loops}))

    def render(self, bindings: dict[str, int], scope: Scope, depth: int) -> str:
        count = self._count(bindings, scope)
        if count is not None and count > MAX_SUM_TERMS:
            clauses = " ".join(f"for {name} in {lo}..{hi}" for name, (lo, hi)
                               in self._spans(bindings, scope))
            raise TemplateError(f"sum(... {clauses}) would have {count} terms (at most "
                                f"{MAX_SUM_TERMS}: more never fit in the "
                                f"{MAX_EXPRESSION_LENGTH} characters of an expression)")
        terms: list[str] = []
        self._terms(0, dict(bindings), scope, depth, terms, [0, 0])
        return "(" + " + ".join(f"({t})" for t in terms) + ")" if terms else "0"

    def _spans(self, bindings: dict[str, int], scope: Scope) -> list:
        """(name, (lo, hi)) of each clause, when no clause's range uses an earlier one."""
        return [(name, (integer(ends[0], bindings, scope), integer(ends[1], bindings, scope)))
                for name, ends in self.loops]

    def _count(self, bindings: dict[str, int], scope: Scope) -> int | None:
        """The number of terms (the product of the clauses' lengths) when it is known
        before expanding: no clause's range uses an index of an earlier clause."""
        own = {name for name, _ in self.loops}
        if any((names_in(ends[0]) | names_in(ends[1])) & own for _, ends in self.loops):
            return None
        count = 1
        for _, ends in self.loops:
            count *= len(integer_range(ends, bindings, scope))
        return count

    def _terms(self, k: int, bindings: dict[str, int], scope: Scope, depth: int,
               out: list[str], spent: list[int]) -> None:
        """Append the terms of clauses k.. to ``out``; ``spent`` holds the index
        combinations visited and the characters written so far, both bounded."""
        if k == len(self.loops):
            out.append(self.body.render(bindings, scope, depth))
            spent[1] += len(out[-1]) + _SHORTEST_TERM - 1
            if spent[1] > MAX_RENDERED_LENGTH:
                raise TemplateError(too_long(spent[1]))
            if len(out) > MAX_SUM_TERMS:
                raise TemplateError(f"sum has more than {MAX_SUM_TERMS} terms (more never "
                                    f"fit in the {MAX_EXPRESSION_LENGTH} characters of an "
                                    "expression)")
            return
        name, ends = self.loops[k]
        for value in integer_range(ends, bindings, scope):
            spent[0] += 1
            if spent[0] > MAX_SUM_VISITS:
                raise TemplateError(f"sum visits more than {MAX_SUM_VISITS} combinations "
                                    "of its indices")
            bindings[name] = value
            self._terms(k + 1, bindings, scope, depth, out, spent)
        bindings.pop(name, None)
