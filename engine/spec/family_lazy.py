"""Reading a templated family without expanding it: what a large N costs only where used.

A family spec read by :func:`.families.expand_families` is written out into N copies of
each entry and every copy is parsed: at N = 10,000 that takes tens of seconds, while the
template path (:mod:`cdyn.engine.model.family_template`) derives and compiles the family
from its templates alone. :func:`templated_spec` reads such a spec at its N without
writing it out:

- the spec is first read the ordinary way at a small *probe* N (every index offset and
  range end of the templates seen at both ends and in the middle, so every kind of entry
  the full expansion makes is parsed and checked once); any problem or warning there, and
  the spec is read the ordinary way at its own N (so every message, with its field, line,
  did-you-mean and "(and 9999 more entries of this template)", is the one it always was);
- the fields the template path reads are then made at the real N directly: the
  coordinate names, the parameter values, the YAML lines of the expanded fields and the
  initial data (:class:`TemplatedValues`, each template parsed once);
- the fields only the expanded model reads (``forces``, ``holonomic`` and its names,
  ``q``, ``q_dot``) are :class:`Deferred`: their length is known, and the first other use
  reads the spec the ordinary way at its N (once) and answers from that expansion, so
  a consumer off the template path sees the same values as before.

Only the shapes below take this path (anything else returns None: the ordinary read):
one index ``1..N`` (periodic or not), one `coordinates` entry of families ``x[i]``,
plain parameters, `boundary`, a `forces` map of ``x[i]`` keys, ``constraints.holonomic``
templates (``for i in A..B`` with A, B an integer or N plus an integer), `initial` maps
of ``x[i]`` keys whose values use the index outside subscripts at most, `simulate`
(one atol), `output` and `workprecision`.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from functools import partial

import sympy as sp

from cdyn.engine.errors import CdynError
from cdyn.engine.spec.families import MAX_FAMILY_SIZE
from cdyn.engine.spec.family_templates import split_items
from cdyn.engine.spec.model_sections import InitialData, _distinct, read_parameters
from cdyn.engine.spec.reader import VELOCITY_SUFFIX, SpecReader
from cdyn.engine.spec.yaml_source import Node, parse_spec_text

#: Sections a spec read this way may have (others: the ordinary read).
SECTIONS = frozenset({"cdyn", "name", "description", "parameters", "indices", "coordinates",
                      "boundary", "forces", "constraints", "initial", "simulate", "output",
                      "workprecision"})
#: Largest N read the ordinary way anyway: the expansion of a small family is cheap, and
#: the shipped specs (N = 3) keep exactly the path they always had.
ORDINARY_MAX_N = 20
#: Index values beyond the templates' largest offset that the probe reads at each end
#: and in the middle (so that an entry touching no boundary is among its entries).
PROBE_MARGIN = 2
_NAME = r"[A-Za-z][A-Za-z0-9_]*"
_MEMBER_RE = re.compile(rf"^\s*({_NAME})\s*\[\s*({_NAME})\s*\]\s*$")
_SUBSCRIPT_RE = re.compile(r"\[([^\[\]]*)\]")
_OFFSET_RE = re.compile(rf"^\s*(?:({_NAME})\s*(?:[+-]\s*(\d+))?|(-?\d+))\s*$")
_FOR_RE = re.compile(rf"^(.*\S)\s+for\s+({_NAME})\s+in\s+(.+?)\s*\.\.\s*(.+?)\s*$", re.DOTALL)
_END_RE = re.compile(rf"^\s*(?:({_NAME})\s*(?:([+-])\s*(\d+))?|(-?\d+))\s*$")
_WORD_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class _Unfit(Exception):
    """The spec is not of the shapes read without expansion (the ordinary read)."""


def templated_spec(root: Node, text: str, source: str, default_name: str,
                   overrides: dict[str, str], build: Callable):
    """The spec read without expanding its family, or None (read it the ordinary way).

    Parameters
    ----------
    root : Node
        The composed YAML tree of ``text`` (not changed).
    text, source, default_name, overrides
        As for :func:`.document.build_spec`.
    build : callable
        :func:`.document.build_spec` itself (the ordinary read: the probe, and the
        expansion behind the :class:`Deferred` fields).

    Returns
    -------
    Spec or None
    """
    try:
        shape = _Shape(root)
        scratch = SpecReader(root, source)
        _, values = read_parameters(scratch, dict(overrides))
        if scratch.problems:
            return None
        N = values.get(shape.size)
        if not isinstance(N, sp.Integer) or not ORDINARY_MAX_N < int(N) <= MAX_FAMILY_SIZE:
            return None
        return _Lazy(shape, int(N), values, text, source, default_name, dict(overrides),
                     build).spec()
    except _Unfit:
        return None


class _Shape:
    """The templates of a spec of the shapes read without expansion (else _Unfit)."""

    def __init__(self, root: Node):
        if root.kind != "map" or set(root.items) - SECTIONS or "indices" not in root.items:
            raise _Unfit
        self.items = root.items
        self._index()
        self._families()
        self.offset = 0  # the largest |offset| or |constant| of a subscript or range end
        self.forces = self._member_map("forces", velocity=False)
        self.rows = self._rows()
        initial = self.items.get("initial")
        self.initial: dict[str, list] = {}
        if initial is not None:
            if initial.kind != "map" or set(initial.items) - {"q", "q_dot", "consistency",
                                                               "tolerance"}:
                raise _Unfit
            for key in ("q", "q_dot"):
                self.initial[key] = self._member_map(f"initial.{key}", key == "q_dot",
                                                     node=initial.items.get(key),
                                                     constant=True)
        for key in ("simulate", "output", "workprecision", "parameters"):
            if key in self.items and _has_subscript_key(self.items[key], True):
                raise _Unfit
        boundary = self.items.get("boundary")
        if boundary is not None and boundary.kind == "map":
            for key in boundary.items:  # x[0], x[N+1]: an integer, or N plus one
                for sub in _SUBSCRIPT_RE.findall(key):
                    self._end(sub)
        simulate = self.items.get("simulate")
        if simulate is not None and simulate.kind == "map" and \
                simulate.items.get("atol", Node("scalar", 0, text="")).kind != "scalar":
            raise _Unfit

    def _index(self) -> None:
        node = self.items["indices"]
        if node.kind != "map" or len(node.items) != 1:
            raise _Unfit
        (self.index, value), = node.items.items()
        if value.kind == "map":
            if set(value.items) - {"range", "periodic"} or "range" not in value.items:
                raise _Unfit
            value = value.items["range"]
        match = re.fullmatch(rf"\s*1\s*\.\.\s*({_NAME})\s*", _scalar_text(value))
        if match is None:
            raise _Unfit
        self.size = match.group(1)

    def _families(self) -> None:
        node = self.items.get("coordinates")
        if node is None or node.kind != "seq" or len(node.items) != 1:
            raise _Unfit
        families = []
        for item in _scalar_text(node.items[0]).split(","):
            match = _MEMBER_RE.match(item)
            if match is None or match.group(2) != self.index:
                raise _Unfit
            families.append(match.group(1))
        self.families = tuple(families)
        # A member name that another family or a parameter could also spell (x1 of x[i]
        # and a family x1, or a parameter x12) clashes only at some N: not read here.
        parameters = self.items.get("parameters")
        names = list(parameters.items) if parameters is not None and \
            parameters.kind == "map" else []
        for f in families:
            spelled = re.compile(rf"^{re.escape(f)}\d*(_dot)?$")
            if any(spelled.match(g) for g in families if g != f) or \
                    any(spelled.match(n) for n in names):
                raise _Unfit

    def _subscripts(self, text: str) -> None:
        """Refuse subscripts other than i+k, i-k or an integer; record the offsets."""
        for sub in _SUBSCRIPT_RE.findall(text):
            match = _OFFSET_RE.match(sub)
            if match is None or (match.group(1) is not None and match.group(1) != self.index):
                raise _Unfit
            self.offset = max(self.offset, abs(int(match.group(2) or match.group(3) or 0)))

    def _body(self, text: str, constant: bool) -> str:
        """A template's text, checked: its index only in subscripts (only outside them
        when ``constant``: an initial value), no sums, for clauses or nested brackets."""
        words = set(_WORD_RE.findall(_SUBSCRIPT_RE.sub("", text)))
        if "[" in _SUBSCRIPT_RE.sub("", text) or {"sum", "for"} & words or \
                (self.index in words and not constant) or (constant and "[" in text):
            raise _Unfit
        self._subscripts(text)
        return text

    def _member_map(self, path: str, velocity: bool, node: Node | None = None,
                    constant: bool = False) -> list:
        """[(family, velocity key, line, value node)] of a map of ``x[i]`` keys."""
        node = self.items.get(path) if node is None else node
        if node is None:
            return []
        if node.kind != "map":
            raise _Unfit
        out, seen = [], set()
        for key, child in node.items.items():
            match = _MEMBER_RE.match(key)
            if match is None or match.group(2) != self.index or child.kind != "scalar" \
                    or child.is_null:
                raise _Unfit
            name, dot = match.group(1), False
            if velocity and name.endswith(VELOCITY_SUFFIX) and \
                    name[:-len(VELOCITY_SUFFIX)] in self.families:
                name, dot = name[:-len(VELOCITY_SUFFIX)], True
            if name not in self.families or name in seen:
                raise _Unfit
            seen.add(name)
            self._body(child.text, constant)
            out.append((name, dot, node.key_lines.get(key, child.line), child))
        return out

    def _rows(self) -> list:
        """[(items, lo, hi, line)] of the holonomic templates; lo, hi (N multiplier,
        constant)."""
        node = self.items.get("constraints")
        if node is None:
            return []
        if node.kind != "map" or set(node.items) != {"holonomic"} or \
                node.items["holonomic"].kind != "seq":
            raise _Unfit
        rows = []
        for entry in node.items["holonomic"].items:
            text = _scalar_text(entry)
            lo, hi = (0, 1), (1, 0)
            match = _FOR_RE.match(text)
            if match is not None:
                if match.group(2) != self.index:
                    raise _Unfit
                text, lo, hi = match.group(1), self._end(match.group(3)), \
                    self._end(match.group(4))
            if "for" in _WORD_RE.findall(text):
                raise _Unfit
            # a row without the index (x[1] - 1) is one row, not one per index value
            if match is None and not any(_OFFSET_RE.match(sub).group(1) for sub in
                                         _SUBSCRIPT_RE.findall(text)):
                raise _Unfit
            items = split_items(self._body(text, False))
            rows.append((len(items), lo, hi, entry.line))
        return rows

    def _end(self, text: str) -> tuple[int, int]:
        match = _END_RE.match(text)
        if match is None or (match.group(1) is not None and match.group(1) != self.size):
            raise _Unfit
        if match.group(4) is not None:
            end = (0, int(match.group(4)))
        else:
            end = (1, (-1 if match.group(2) == "-" else 1) * int(match.group(3) or 0))
        self.offset = max(self.offset, abs(end[1]))
        return end


def _scalar_text(node: Node) -> str:
    if node.kind != "scalar" or node.is_null:
        raise _Unfit
    return node.text


def _has_subscript_key(node: Node, values: bool) -> bool:
    """Whether a key (or, with ``values``, a text) below ``node`` has a subscript."""
    stack = [node]
    while stack:
        n = stack.pop()
        if n.kind == "map":
            if any("[" in k for k in n.items):
                return True
            stack.extend(n.items.values())
        elif n.kind == "seq":
            stack.extend(n.items)
        elif values and "[" in n.text:
            return True
    return False


class _Lazy:
    """One spec read without expansion (see :func:`templated_spec`)."""

    def __init__(self, shape: _Shape, N: int, values: dict, text: str, source: str,
                 default_name: str, overrides: dict[str, str], build: Callable):
        self.shape, self.N, self.values = shape, N, values
        self.text, self.source, self.default_name = text, source, default_name
        self.overrides, self.build = overrides, build
        self._expanded = None

    def read(self, N: int | None = None):
        """The ordinary read at ``N`` (a probe) or at the spec's own N (cached)."""
        if N is None and self._expanded is not None:
            return self._expanded
        overrides = self.overrides if N is None else {**self.overrides,
                                                      self.shape.size: str(N)}
        _, root = parse_spec_text(self.text, self.source)
        spec = self.build(root, self.text, self.source, self.default_name, overrides,
                          templated=False)
        if N is None:
            self._expanded = spec
        return spec

    def spec(self):
        shape, N = self.shape, self.N
        probe_N = 2 * (shape.offset + PROBE_MARGIN) + 1
        try:
            probe = self.read(probe_N)
        except CdynError:
            return None  # the ordinary read at N says what is wrong, as it always did
        if probe.warnings or len(probe.coordinates) != probe_N * len(shape.families):
            return None
        coordinates = tuple(f"{f}{k}" for k in range(1, N + 1) for f in shape.families)
        n = len(coordinates)
        h = sum(items * max(0, _end(hi, N) - _end(lo, N) + 1)
                for items, lo, hi, _ in shape.rows)
        lines = self._lines(probe.lines, coordinates)
        initial = probe.initial
        if shape.initial:
            initial = InitialData(
                q=TemplatedValues(self, "q", shape.initial["q"], ""),
                q_dot=TemplatedValues(self, "q_dot", shape.initial["q_dot"],
                                      VELOCITY_SUFFIX),
                guess={}, consistency=probe.initial.consistency,
                tolerance=probe.initial.tolerance)
        return dataclasses.replace(
            probe, coordinates=coordinates,
            q=Deferred(partial(_symbols, coordinates, ""), n),
            q_dot=Deferred(partial(_symbols, coordinates, VELOCITY_SUFFIX), n),
            parameter_values=dict(self.values), mass=sp.eye(n),
            forces=self._field("forces", n), holonomic=self._field("holonomic", h),
            holonomic_names=Deferred(self._row_names, h), initial=initial,
            lines=lines)

    def _row_names(self) -> tuple[str, ...]:
        """The names of the holonomic rows as the ordinary read gives them
        (``constraints.holonomic[i=7]``, told apart by line or item where two templates
        or the items of one share a name)."""
        shape, N, rows = self.shape, self.N, []
        for items, lo, hi, line in shape.rows:
            for k in range(_end(lo, N), _end(hi, N) + 1):
                rows.extend([(f"constraints.holonomic[{shape.index}={k}]", line)] * items)
        return tuple(_distinct(rows))

    def _field(self, name: str, length: int) -> Deferred:
        """The expanded spec's field ``name``, read on first use (a partial, not a
        lambda: a Spec is pickled to the workers of a sweep)."""
        return Deferred(partial(_expanded_field, self, name), length)

    def _lines(self, probe: dict, coordinates: tuple[str, ...]) -> dict:
        """The YAML line of each field at N: the probe's, with each group of expanded
        entries (``forces.y7``, ``constraints.holonomic[6]``, ``initial.q.x7``) written
        out for N in the place of the probe's group."""
        shape, N = self.shape, self.N
        groups = {"forces": [(f"forces.{f}{k}", line) for f, _, line, _ in shape.forces
                             for k in range(1, N + 1)]}
        rows = []
        for items, lo, hi, line in shape.rows:
            rows.extend([line] * (items * max(0, _end(hi, N) - _end(lo, N) + 1)))
        groups["constraints.holonomic"] = [(f"constraints.holonomic[{k}]", line)
                                           for k, line in enumerate(rows)]
        for key, suffix in (("q", ""), ("q_dot", VELOCITY_SUFFIX)):
            groups[f"initial.{key}"] = [
                (f"initial.{key}.{f}{k}{suffix}", line)
                for f, _, line, _ in shape.initial.get(key, ()) for k in range(1, N + 1)]
        out: dict[str, int] = {}
        for key, line in probe.items():
            group = _group_of(key)
            if group is None:
                out[key] = line
            elif group in groups:
                out.update(groups.pop(group))
        for rest in groups.values():
            out.update(rest)
        return out


def _group_of(key: str) -> str | None:
    """The group of expanded entries a field of the probe belongs to, or None."""
    if re.fullmatch(r"forces\.\w+", key):
        return "forces"
    if re.fullmatch(r"constraints\.holonomic\[\d+\]", key):
        return "constraints.holonomic"
    match = re.fullmatch(r"(initial\.q(?:_dot)?)\.\w+", key)
    return match.group(1) if match else None


def _expanded_field(lazy: _Lazy, name: str):
    return getattr(lazy.read(), name)


def _end(end: tuple[int, int], N: int) -> int:
    return end[0] * N + end[1]


def _symbols(coordinates: tuple[str, ...], suffix: str) -> tuple[sp.Symbol, ...]:
    """The symbols of the coordinates (``suffix`` ``_dot``: of their velocities), as the
    ordinary read makes them."""
    return tuple(sp.Symbol(c + suffix, real=True) for c in coordinates)


class Deferred(Sequence):
    """A field made on first use (for ``forces`` and ``holonomic``: the expanded spec's,
    read once the ordinary way).

    Its length is known without making it; anything else (items, iteration, arithmetic,
    attributes: a Matrix's ``shape``) is answered by the field itself.
    """

    def __init__(self, make: Callable, length: int):
        self._make, self._length, self._value = make, length, None

    def expanded(self):
        """The field as the ordinary read gives it."""
        if self._value is None:
            self._value = self._make()
        return self._value

    def __len__(self) -> int:
        return self._length

    def __getitem__(self, key):
        return self.expanded()[key]

    def __iter__(self) -> Iterator:
        return iter(self.expanded())

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.expanded(), name)

    def __eq__(self, other) -> bool:
        return self.expanded() == (other.expanded() if isinstance(other, Deferred)
                                   else other)

    __hash__ = None

    def __add__(self, other):
        return self.expanded() + other

    def __radd__(self, other):
        return other + self.expanded()

    def __repr__(self) -> str:
        return repr(self.expanded())


class TemplatedValues(Mapping):
    """The initial values of one `initial` map at N, each template parsed once.

    Keys are in the ordinary read's order (``x1 .. xN, y1 .. yN``); an item is the exact
    value of its template at its index (the index replaced by the integer: the sympy
    expression the ordinary read's parse of the written-out text gives), made when it is
    read. (Rounding each value to a double directly, in mpmath over the whole range, is
    ten times faster but differs from sympy's float() of the exact value in the last
    bit for about one value in ten: the run's start would not be the same.)
    """

    def __init__(self, lazy: _Lazy, group: str, entries: list, suffix: str):
        self._N = lazy.N
        self._index = sp.Symbol(lazy.shape.index, integer=True)
        names = {**lazy.values, lazy.shape.index: self._index}
        self._keys: dict[str, tuple[int, int]] = {}
        self._templates = []
        for t, (family, _, _, node) in enumerate(entries):
            self._templates.append(self._parse(node, names, self._index))
            for k in range(1, lazy.N + 1):
                self._keys[f"{family}{k}{suffix}"] = (t, k)

    @staticmethod
    def _parse(node: Node, names: dict, index: sp.Symbol) -> sp.Expr:
        """The template's value as the ordinary read parses it (``reader.expression``),
        with the index a symbol."""
        value = SpecReader(node, "<template>").expression(node, "initial", names)
        if value is None or value.free_symbols - {index}:
            raise _Unfit  # the probe read it: not reached for a spec it accepted
        return value

    def __getitem__(self, key: str) -> sp.Expr:
        t, k = self._keys[key]
        expr = self._templates[t]
        return expr.xreplace({self._index: sp.Integer(k)}) if expr.free_symbols else expr

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    def __contains__(self, key: object) -> bool:
        return key in self._keys
