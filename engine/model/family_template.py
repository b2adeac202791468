"""An indexed family derived once, with its index symbolic: the template path.

A family spec (``indices: {i: 1..N}``, ``x[i]``, ``x[i-1]``, ...) is expanded by the spec
reader into N copies of each entry; deriving and compiling that expansion grows with N.
Every copy of one entry has the same derivative pattern relative to its index, so this
module reads the *templates* themselves (from the spec's text) and derives each once:
the members an entry names (``x[i]``, ``x[i-1]``, ``y_dot[i+1]``) become distinct
symbols, one per (family, offset), and a holonomic row ``phi(i)`` gives its Jacobian
entries d phi / d x[i+o] and its b = -(d phi_dot / d q) q_dot - d phi_dot / d t once, for
every i. The numeric model (:mod:`cdyn.engine.numeric.family_model`) and the C generator
(:mod:`cdyn.engine.compiled.family_codegen`) evaluate these templates over the index
range with N read at run time (it is a parameter), so one derivation and one library
serve every N.

What fits (anything else returns a reason and keeps the expanded path):

- one index, ``1..N`` (N a parameter), periodic or not;
- ``coordinates``: one entry of families subscripted by the index alone (``"x[i], y[i]"``);
- ``parameters``: plain ones, declared before any indexed one; indexed parameters
  (``theta[i]``) only outside the dynamics (in ``initial``);
- ``boundary``: constant subscripts (``x[0]: 0``) or N plus a constant (``x[N+1]: 0``)
  whose values use parameters only;
- ``forces``: a map ``"x[i]": EXPR``; ``constraints.holonomic``: a list of templates,
  each optionally ending in ``for i in A..B`` with A, B an integer or N plus an integer;
- ``definitions``: indexed ones (``r2[i]: ...``), substituted where they are used;
- ``invariants``: ``sum(EXPR for i in 1..N)``;
- the default identity mass (no ``mass``, ``potential``, ``kinetic_energy``,
  ``dissipation``, nonholonomic constraints or ``events``).

Subscripts are ``i``, ``i+k`` or ``i-k``; a subscript outside 1..N is the boundary value
(periodic: wrapped).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import sympy as sp

from cdyn.engine.errors import CdynError
from cdyn.engine.spec.document import Spec
from cdyn.engine.spec.expressions import parse_expression
from cdyn.engine.spec.yaml_source import Node, parse_spec_text

#: The top-level sections a templated family may have (the others keep the expanded
#: path: their entries are not templates of the dynamics, or not yet read here).
ALLOWED_SECTIONS = frozenset({
    "cdyn", "name", "description", "parameters", "indices", "coordinates", "boundary",
    "forces", "constraints", "definitions", "invariants", "initial", "simulate", "output",
    "units", "draw", "reference", "workprecision", "sweep"})
_MEMBER_RE = re.compile(r"\b([A-Za-z][A-Za-z0-9_]*)\s*\[([^\[\]]*)\]")
_SUBSCRIPT_RE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_]*)\s*(?:([+-])\s*(\d+))?\s*$")
_FOR_RE = re.compile(r"^(.*\S)\s+for\s+([A-Za-z]\w*)\s+in\s+(\S+)\s*\.\.\s*(\S+)\s*$",
                     re.DOTALL)
_SUM_RE = re.compile(r"^\s*sum\((.*)\s+for\s+([A-Za-z]\w*)\s+in\s+1\s*\.\.\s*([A-Za-z]\w*)"
                     r"\s*\)\s*$", re.DOTALL)
_END_RE = re.compile(r"^\s*(?:([A-Za-z]\w*)\s*(?:([+-])\s*(\d+))?|(-?\d+))\s*$")
#: The placeholder name of member k while a template is parsed (no spec name can clash:
#: spec names may not start with an underscore).
_PLACEHOLDER = "_cdyn_member_{}"


class NotTemplated(Exception):
    """The family does not fit the template path (the message says which construct)."""


@dataclass(frozen=True, order=True)
class Member:
    """One member of a template: family ``family`` (index into the coordinate families)
    at the index plus ``offset``; its velocity when ``velocity``."""

    family: int
    offset: int
    velocity: bool = False


@dataclass
class Entry:
    """One template: its expression in the member symbols, the index symbol, t and the
    parameters, and the members it names (in a fixed order)."""

    expr: sp.Expr
    members: tuple[Member, ...]


@dataclass
class Row(Entry):
    """A holonomic template over i = lo..hi (each end ``(N multiplier, constant)``), with
    its derivatives: ``jac`` d phi/d member (nonzero ones only, position members),
    ``phi_dot`` and ``b``."""

    lo: tuple[int, int] = (0, 1)
    hi: tuple[int, int] = (1, 0)
    jac: dict = field(default_factory=dict)
    phi_dot: sp.Expr = sp.S.Zero
    b: sp.Expr = sp.S.Zero


@dataclass
class FamilyTemplate:
    """The templates of one family spec, derived once (see the module docstring).

    Attributes
    ----------
    index : sympy.Symbol
        The index i (its value, a number, where an entry uses it outside a subscript).
    size : str
        The parameter N of ``1..N``; ``size_position`` its place in the parameter vector.
    periodic : bool
    families : tuple of str
        The coordinate families, in the order of one entry (x, y: x1, y1, x2, ...).
    scalar_parameters : tuple of str
        The plain parameters: the first entries of the parameter vector, for every N.
    p_symbols : tuple of sympy.Symbol
        The plain parameters' symbols (``p[0]``, ``p[1]``, ... in generated code).
    indexed_parameters : int
        How many indexed parameter families follow them (N entries each).
    t : sympy.Symbol
    boundary : dict
        (family, subscript) -> value (a sympy expression of the parameters).
    boundary_end : dict
        (family, k) -> the value at subscript N + k (a key ``x[N+1]``), likewise.
    forces : list of Entry or None, one per family
    rows : list of Row
    invariants : list of (name, Entry)
        Each the sum of its entry over i = 1..N.
    """

    index: sp.Symbol
    size: str
    size_position: int
    periodic: bool
    families: tuple[str, ...]
    scalar_parameters: tuple[str, ...]
    p_symbols: tuple[sp.Symbol, ...]
    indexed_parameters: int
    t: sp.Symbol
    boundary: dict
    forces: list
    rows: list
    invariants: list
    boundary_end: dict = field(default_factory=dict)

    def boundary_at(self, family: int, j: int, N: int) -> sp.Expr | None:
        """The boundary value of ``family`` at subscript j for size N, or None."""
        value = self.boundary.get((family, j))
        return value if value is not None else self.boundary_end.get((family, j - N))

    def symbol(self, member: Member) -> sp.Symbol:
        """The symbol that stands for ``member`` in the templates."""
        name = self.families[member.family] + ("_dot" if member.velocity else "")
        return sp.Symbol(f"{name}@{member.offset}", real=True)

    def key_text(self) -> str:
        """Everything the derived templates are, as text (hashed into the library's cache
        key): never N or a parameter's value, so every N has the same key."""
        parts = [f"index {self.index} size {self.size}@{self.size_position} periodic "
                 f"{self.periodic} families {self.families} parameters "
                 f"{self.scalar_parameters} indexed {self.indexed_parameters}",
                 f"boundary {sorted((k, str(v)) for k, v in self.boundary.items())}"]
        if self.boundary_end:  # (absent before N-relative boundary keys: same keys as then)
            parts.append("boundary at N+k "
                         f"{sorted((k, str(v)) for k, v in self.boundary_end.items())}")
        for f, e in enumerate(self.forces):
            parts.append(f"force {f}: {None if e is None else (str(e.expr), e.members)}")
        for r in self.rows:
            parts.append(f"row {r.lo} {r.hi}: {r.expr} {r.members}")
        for name, e in self.invariants:
            parts.append(f"invariant {name}: {e.expr} {e.members}")
        return "\n".join(parts)

    def members_in(self, expr: sp.Expr) -> tuple[Member, ...]:
        """The members ``expr`` names (positions and velocities), sorted."""
        out = set()
        for s in expr.free_symbols:
            if "@" in s.name:
                name, offset = s.name.split("@")
                velocity = name.endswith("_dot") and name[:-4] in self.families
                out.add(Member(self.families.index(name[:-4] if velocity else name),
                               int(offset), velocity))
        return tuple(sorted(out))

    def size_of(self, p) -> int:
        """N as given by the parameter vector ``p``."""
        return int(round(float(p[self.size_position])))

    def end(self, end: tuple[int, int], N: int) -> int:
        return end[0] * N + end[1]


def templated_family(spec: Spec) -> tuple[FamilyTemplate | None, str]:
    """The spec's family derived on the template path, or (None, why not).

    Parameters
    ----------
    spec : Spec
        A loaded (expanded) spec; its text is read again for the templates.
    """
    if not spec.index_parameters:
        return None, "not an indexed family"
    try:
        _, root = parse_spec_text(spec.text, spec.source)
        return _Reader(spec, root).read(), "templated"
    except NotTemplated as exc:
        return None, str(exc)
    except CdynError as exc:  # a template the expression parser refuses as it stands
        return None, f"a template is not an expression of its members ({exc})"


def _text(node: Node | None, what: str) -> str:
    if node is None or node.kind != "scalar":
        raise NotTemplated(f"{what} is not one expression")
    return node.text


class _Reader:
    """Reads the templates of ``root`` (see :func:`templated_family`)."""

    def __init__(self, spec: Spec, root: Node):
        self.spec, self.root = spec, root
        self.items = root.items if root.kind == "map" else {}

    def read(self) -> FamilyTemplate:
        spec = self.spec
        extra = set(self.items) - ALLOWED_SECTIONS
        if extra:
            raise NotTemplated(f"section {sorted(extra)[0]!r} is not read on the template "
                               "path")
        if spec.unilateral:  # their gaps are read by the expanded path's model only
            raise NotTemplated("unilateral constraints are not templated")
        if spec.nonholonomic or spec.events or spec.mass_kind != "identity" \
                or spec.potential is not None:
            raise NotTemplated("only the default identity mass and holonomic constraints "
                               "are templated")
        self._indices()
        self._families()
        self._parameters()
        self.definitions = self._definitions()
        self.boundary, boundary_end = self._boundary()
        forces = self._forces()
        rows = self._rows()
        invariants = self._invariants()
        return FamilyTemplate(self.i, self.size, self.size_position, self.periodic,
                              self.families, self.scalars, self.p_symbols,
                              self.n_indexed, spec.t, self.boundary, forces, rows,
                              invariants, boundary_end)

    # --- sections -------------------------------------------------------------------
    def _indices(self) -> None:
        node = self.items.get("indices")
        if node is None or node.kind != "map" or len(node.items) != 1:
            raise NotTemplated("the template path takes exactly one index")
        (name, value), = node.items.items()
        self.periodic = False
        if value.kind == "map":
            keys = set(value.items) - {"range", "periodic"}
            if keys or "range" not in value.items:
                raise NotTemplated("index options other than range and periodic")
            periodic = value.items.get("periodic")
            self.periodic = periodic is not None and periodic.text.strip().lower() == "true"
            value = value.items["range"]
        match = re.fullmatch(r"\s*1\s*\.\.\s*([A-Za-z]\w*)\s*", _text(value, "the range"))
        if match is None:
            raise NotTemplated("the index range is not 1..N")
        self.index_name, self.size = name, match.group(1)
        self.i = sp.Symbol(name, integer=True)

    def _families(self) -> None:
        node = self.items.get("coordinates")
        if node is None or node.kind != "seq" or len(node.items) != 1:
            raise NotTemplated("coordinates are not one entry of families")
        families = []
        for item in _text(node.items[0], "coordinates").split(","):
            m = _MEMBER_RE.fullmatch(item.strip())
            if m is None or m.group(2).strip() != self.index_name:
                raise NotTemplated(f"coordinate {item.strip()!r} is not NAME[{self.index_name}]")
            families.append(m.group(1))
        self.families = tuple(families)
        if len(self.spec.coordinates) % len(families):
            raise NotTemplated("the coordinates are not whole families")

    def _parameters(self) -> None:
        node = self.items.get("parameters")
        keys = list(node.items) if node is not None and node.kind == "map" else []
        scalars = [k for k in keys if "[" not in k]
        indexed = [k for k in keys if "[" in k]
        names = tuple(self.spec.parameters)
        if tuple(names[:len(scalars)]) != tuple(scalars) or self.size not in scalars:
            raise NotTemplated("plain parameters do not come first")
        self.scalars = tuple(scalars)
        self.indexed_names = {k.split("[")[0].strip() for k in indexed}
        self.n_indexed = len(indexed)
        self.size_position = scalars.index(self.size)
        self.p_symbols = tuple(self.spec.parameters[k] for k in scalars)
        self.names = {k: self.spec.parameters[k] for k in scalars}
        self.names["t"] = self.spec.t
        self.names[self.index_name] = self.i

    def _definitions(self) -> dict:
        node = self.items.get("definitions")
        out = {}
        if node is None:
            return out
        if node.kind != "map":
            raise NotTemplated("definitions are not a map")
        for key, value in node.items.items():
            m = _MEMBER_RE.fullmatch(key.strip())
            if m is None or m.group(2).strip() != self.index_name:
                raise NotTemplated(f"definition {key!r} is not indexed by "
                                   f"{self.index_name} alone")
            out[m.group(1)] = self.entry(_text(value, f"definitions.{key}"))
        return out

    def _boundary(self) -> dict:
        """(constant subscript keys, N + k keys): (family, subscript or k) -> value."""
        node = self.items.get("boundary")
        out, end = {}, {}
        if node is None:
            return out, end
        after_end = re.compile(rf"\s*{re.escape(self.size)}\s*\+\s*(\d+)\s*")
        for key, value in node.items.items():
            m = _MEMBER_RE.fullmatch(key.strip())
            constant = m is not None and re.fullmatch(r"\s*-?\d+\s*", m.group(2))
            beyond = m is not None and after_end.fullmatch(m.group(2))
            if m is None or m.group(1) not in self.families or not (constant or beyond):
                raise NotTemplated(f"boundary {key!r} is not a family member at a "
                                   "constant subscript or N plus one")
            expr = parse_expression(_text(value, f"boundary.{key}"), self.names)
            if expr.free_symbols - set(self.p_symbols):
                raise NotTemplated(f"boundary {key!r} is not a value of the parameters")
            if constant:
                out[(self.families.index(m.group(1)), int(m.group(2)))] = expr
            else:
                end[(self.families.index(m.group(1)), int(beyond.group(1)))] = expr
        return out, end

    def _forces(self) -> list:
        node = self.items.get("forces")
        out = [None] * len(self.families)
        if node is None:
            return out
        if node.kind != "map":
            raise NotTemplated("forces are not a map of family members")
        for key, value in node.items.items():
            m = _MEMBER_RE.fullmatch(key.strip())
            if m is None or m.group(1) not in self.families or \
                    m.group(2).strip() != self.index_name:
                raise NotTemplated(f"force key {key!r} is not NAME[{self.index_name}]")
            out[self.families.index(m.group(1))] = self.entry(_text(value, f"forces.{key}"))
        return out

    def _rows(self) -> list:
        node = self.items.get("constraints")
        if node is None:
            return []
        if node.kind != "map" or set(node.items) - {"holonomic"}:
            raise NotTemplated("only holonomic constraints are templated")
        rows = []
        for k, item in enumerate(node.items["holonomic"].items):
            text = _text(item, f"constraints.holonomic[{k}]")
            lo, hi = (0, 1), (1, 0)
            m = _FOR_RE.match(text)
            if m is not None:
                if m.group(2) != self.index_name:
                    raise NotTemplated("a for clause over another index")
                text, lo, hi = m.group(1), self._end(m.group(3)), self._end(m.group(4))
            entry = self.entry(text)
            rows.append(self._derive(entry, lo, hi))
        if len(self.spec.holonomic) != sum(
                max(0, (r.hi[0] - r.lo[0]) * self._n() + r.hi[1] - r.lo[1] + 1) for r in rows):
            raise NotTemplated("the rows do not count as the expansion's")
        return rows

    def _n(self) -> int:
        return int(self.spec.parameter_values[self.size])

    def _end(self, text: str) -> tuple[int, int]:
        m = _END_RE.match(text)
        if m is None:
            raise NotTemplated(f"range end {text!r} is not an integer or N plus one")
        if m.group(4) is not None:
            return (0, int(m.group(4)))
        if m.group(1) != self.size:
            raise NotTemplated(f"range end {text!r} is not an integer or N plus one")
        return (1, (-1 if m.group(2) == "-" else 1) * int(m.group(3) or 0))

    def _invariants(self) -> list:
        node = self.items.get("invariants")
        out = []
        if node is None:
            return out
        for name, value in node.items.items():
            m = _SUM_RE.match(_text(value, f"invariants.{name}"))
            if m is None or m.group(2) != self.index_name or m.group(3) != self.size:
                raise NotTemplated(f"invariant {name!r} is not sum(... for "
                                   f"{self.index_name} in 1..{self.size})")
            out.append((name, self.entry(m.group(1))))
        return out

    # --- one template ---------------------------------------------------------------
    def entry(self, text: str) -> Entry:
        """The template ``text`` in member symbols (definitions substituted)."""
        placeholders, names, shifts = {}, dict(self.names), {}

        def member(match: re.Match) -> str:
            name, sub = match.group(1), match.group(2)
            s = _SUBSCRIPT_RE.match(sub)
            if s is None or s.group(1) != self.index_name:
                raise NotTemplated(f"subscript {sub!r} is not {self.index_name} plus or "
                                   "minus an integer")
            offset = (-1 if s.group(2) == "-" else 1) * int(s.group(3) or 0)
            key = (name, offset)
            if key not in placeholders:
                placeholders[key] = _PLACEHOLDER.format(len(placeholders))
            return placeholders[key]

        body = _MEMBER_RE.sub(member, text)
        for (name, offset), placeholder in placeholders.items():
            velocity = name.endswith("_dot") and name[:-4] in self.families
            base = name[:-4] if velocity else name
            if base in self.families:
                names[placeholder] = self.symbol(Member(self.families.index(base), offset,
                                                        velocity))
            elif not velocity and name in getattr(self, "definitions", {}):
                names[placeholder] = self.definitions[name].expr
                shifts[placeholder] = offset
            else:
                raise NotTemplated(f"{name}[...] is not a coordinate family or an indexed "
                                   "definition")
        expr = parse_expression(body, names)
        for placeholder, offset in shifts.items():  # a definition used at a neighbour
            if offset:
                expr = expr.xreplace({names[placeholder]: self._shift(names[placeholder],
                                                                      offset)})
        members = tuple(sorted(self._member_of(s) for s in expr.free_symbols
                               if "@" in s.name))
        allowed = set(self.p_symbols) | {self.spec.t, self.i} | {
            self.symbol(mm) for mm in members}
        if expr.free_symbols - allowed:
            raise NotTemplated(f"{sorted(map(str, expr.free_symbols - allowed))} in a "
                               "template")
        return Entry(expr, members)

    def symbol(self, member: Member) -> sp.Symbol:
        name = self.families[member.family] + ("_dot" if member.velocity else "")
        return sp.Symbol(f"{name}@{member.offset}", real=True)

    def _member_of(self, s: sp.Symbol) -> Member:
        name, offset = s.name.split("@")
        velocity = name.endswith("_dot") and name[:-4] in self.families
        return Member(self.families.index(name[:-4] if velocity else name), int(offset),
                      velocity)

    def _shift(self, expr: sp.Expr, offset: int) -> sp.Expr:
        subs = {s: self.symbol(Member(m.family, m.offset + offset, m.velocity))
                for s in expr.free_symbols if "@" in s.name for m in [self._member_of(s)]}
        return expr.xreplace(subs).xreplace({self.i: self.i + offset})

    def _derive(self, entry: Entry, lo, hi) -> Row:
        """A holonomic template's Jacobian entries, phi_dot and b, derived once."""
        if any(m.velocity for m in entry.members):
            raise NotTemplated("a holonomic template names a velocity")
        jac = {}
        for m in entry.members:
            d = sp.diff(entry.expr, self.symbol(m))
            if d != 0:
                jac[m] = d
        t = self.spec.t
        v = {m: self.symbol(Member(m.family, m.offset, True)) for m in entry.members}
        phi_dot = sum((d * v[m] for m, d in jac.items()), sp.S.Zero) + sp.diff(entry.expr, t)
        b = -(sum((sp.diff(phi_dot, self.symbol(m)) * v[m] for m in entry.members),
                  sp.S.Zero) + sp.diff(phi_dot, t))
        return Row(entry.expr, entry.members, lo, hi, jac, phi_dot, sp.expand(b))
