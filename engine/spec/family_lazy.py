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
  coordinate names, the parameters and their values (an indexed parameter's values made
  on first use), the YAML lines of the expanded fields and the initial data
  (:mod:`.family_lazy_values`, each template parsed once);
- the fields only the expanded model reads (``forces``, ``holonomic`` and its names,
  ``q``, ``q_dot``, ``definitions``, ``invariants``) are :class:`Deferred`: their length
  is known, and the first other use reads the spec the ordinary way at its N (once) and
  answers from that expansion, so a consumer off the template path sees the same values
  as before (or, past the ordinary read's limits on a written-out entry, its refusal).

Only the shapes below take this path (anything else returns None: the ordinary read):
one index ``1..N`` (periodic or not), one `coordinates` entry of families ``x[i]``,
plain parameters followed by indexed ones (``theta[i]: 2*pi*i/N``, whose values may
name earlier indexed parameters at ``[i]``), `boundary`, `definitions` of ``r2[i]``
keys, a `forces` map of ``x[i]`` keys, ``constraints.holonomic`` templates (``for i in
A..B`` with A, B an integer or N plus an integer), `invariants` that are each
``sum(EXPR for i in 1..N)``, `initial` maps of ``x[i]`` keys whose values use the index
outside subscripts and indexed parameters at ``[i]`` at most, `simulate` (one atol),
`output` and `workprecision`; ``--set`` of plain parameters only.

The sums of `invariants` and the definitions are not written out on this path (the
template path evaluates them per index), so the limits the ordinary read puts on a
written-out expression (a sum of at most 1,666 terms, 10,000 characters, 4,000 nodes:
the ring's invariant to N of about 280) and on the whole expansion (100,000 entries)
do not stop a spec read this way (a consumer of an expanded field gets the refusal).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from functools import partial

import sympy as sp

from cdyn.engine.errors import CdynError
from cdyn.engine.spec.families import MAX_FAMILY_SIZE
from cdyn.engine.spec.family_lazy_values import (
    Deferred,
    IndexedTemplates,
    ParameterValues,
    TemplatedValues,
    UnfitTemplate,
)
from cdyn.engine.spec.family_templates import split_items
from cdyn.engine.spec.model_sections import InitialData, _distinct, read_parameters
from cdyn.engine.spec.reader import VELOCITY_SUFFIX, SpecReader
from cdyn.engine.spec.yaml_source import Node, parse_spec_text

__all__ = ["Deferred", "TemplatedValues", "templated_spec"]

#: Sections a spec read this way may have (others: the ordinary read).
SECTIONS = frozenset({"cdyn", "name", "description", "parameters", "indices", "coordinates",
                      "boundary", "definitions", "forces", "constraints", "invariants",
                      "initial", "simulate", "output", "workprecision"})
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
_SUM_RE = re.compile(rf"^\s*sum\((.*)\s+for\s+({_NAME})\s+in\s+1\s*\.\.\s*({_NAME})\s*\)\s*$",
                     re.DOTALL)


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
        if set(overrides) - set(shape.plain):
            return None  # --set of an expanded name (theta3): the ordinary read
        scratch = SpecReader(shape.plain_root(root), source)
        _, values = read_parameters(scratch, dict(overrides))
        if scratch.problems:
            return None
        N = values.get(shape.size)
        if not isinstance(N, sp.Integer) or not ORDINARY_MAX_N < int(N) <= MAX_FAMILY_SIZE:
            return None
        return _Lazy(shape, int(N), values, text, source, default_name, dict(overrides),
                     build).spec()
    except (_Unfit, UnfitTemplate):
        return None


class _Shape:
    """The templates of a spec of the shapes read without expansion (else _Unfit)."""

    def __init__(self, root: Node):
        if root.kind != "map" or set(root.items) - SECTIONS or "indices" not in root.items:
            raise _Unfit
        self.items = root.items
        self._index()
        self._parameters()
        self._families()
        self.offset = 0  # the largest |offset| or |constant| of a subscript or range end
        self.definitions = self._indexed_map("definitions", constant=False)
        self.invariants = self._invariants()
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
        for child in self.indexed.values():
            self._body(child.text, True)
        for key in ("simulate", "output", "workprecision"):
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
        # A member name that another indexed name or a plain one could also spell (x1 of
        # x[i] and a family x1, a parameter x12, a definition x1[i]) clashes only at
        # some N: not read here.
        node = self.items.get("definitions")
        defined = [] if node is None or node.kind != "map" else \
            [m.group(1) if (m := _MEMBER_RE.match(k)) else k for k in node.items]
        indexed = families + list(self.indexed) + defined
        for k, f in enumerate(indexed):
            spelled = re.compile(rf"^{re.escape(f)}\d*(_dot)?$")
            if any(spelled.match(g) for j, g in enumerate(indexed) if j != k) or \
                    any(spelled.match(n) for n in self.plain):
                raise _Unfit

    def _parameters(self) -> None:
        """The plain parameters, then the indexed ones ``NAME[i]`` (in that order)."""
        node = self.items.get("parameters")
        self.plain: list[str] = []
        self.indexed: dict[str, Node] = {}
        #: (section, indexed name) -> the YAML line of its key
        self.key_lines: dict[tuple[str, str], int] = {}
        if node is None:
            return
        if node.kind != "map":
            raise _Unfit
        for key, child in node.items.items():
            match = _MEMBER_RE.match(key)
            if match is None:
                if "[" in key or self.indexed:
                    raise _Unfit  # the template path reads plain parameters first
                self.plain.append(key)
            elif match.group(2) != self.index or child.kind != "scalar" or child.is_null:
                raise _Unfit
            else:
                self.indexed[match.group(1)] = child
                self.key_lines[("parameters", match.group(1))] = \
                    node.key_lines.get(key, child.line)

    def plain_root(self, root: Node) -> Node:
        """``root`` with its plain parameters alone (read as the ordinary read does)."""
        node = self.items.get("parameters")
        if node is None or not self.indexed:
            return root
        keep = {k: v for k, v in node.items.items() if k in self.plain}
        params = dataclasses.replace(node, items=keep, key_lines={
            k: v for k, v in node.key_lines.items() if k in keep})
        return dataclasses.replace(root, items={**root.items, "parameters": params})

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
                (self.index in words and not constant):
            raise _Unfit
        if constant:  # an indexed parameter at the index itself, no other subscript
            if self.indexed:
                names = "|".join(re.escape(n) for n in self.indexed)
                text = re.sub(rf"\b({names})\s*\[\s*{re.escape(self.index)}\s*\]", "",
                              text)
            if "[" in text:
                raise _Unfit
            return text
        self._subscripts(text)
        return text

    def _indexed_map(self, path: str, constant: bool) -> list[tuple[str, Node]]:
        """[(name, value node)] of a map of ``NAME[i]`` keys (`definitions`)."""
        node = self.items.get(path)
        if node is None:
            return []
        if node.kind != "map":
            raise _Unfit
        out = []
        for key, child in node.items.items():
            match = _MEMBER_RE.match(key)
            if match is None or match.group(2) != self.index:
                raise _Unfit
            self._body(_scalar_text(child), constant)
            out.append((match.group(1), child))
            self.key_lines[(path, match.group(1))] = node.key_lines.get(key, child.line)
        return out

    def _invariants(self) -> list[str]:
        """The names of the invariants, each ``sum(EXPR for i in 1..N)``."""
        node = self.items.get("invariants")
        if node is None:
            return []
        if node.kind != "map":
            raise _Unfit
        for child in node.items.values():
            match = _SUM_RE.match(_scalar_text(child))
            if match is None or match.group(2) != self.index or match.group(3) != self.size:
                raise _Unfit
            self._body(match.group(1), False)
        return list(node.items)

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
        templates = IndexedTemplates(shape.index, self.values, list(shape.indexed.items()),
                                     N)
        parameters = {k: probe.parameters[k] for k in shape.plain}
        parameters.update((f"{name}{k}", sp.Symbol(f"{name}{k}", real=True))
                          for name in shape.indexed for k in range(1, N + 1))
        initial = probe.initial
        if shape.initial:
            initial = InitialData(
                q=TemplatedValues(templates, N, shape.initial["q"], ""),
                q_dot=TemplatedValues(templates, N, shape.initial["q_dot"],
                                      VELOCITY_SUFFIX),
                guess={}, consistency=probe.initial.consistency,
                tolerance=probe.initial.tolerance)
        return dataclasses.replace(
            probe, coordinates=coordinates,
            q=Deferred(partial(_symbols, coordinates, ""), n),
            q_dot=Deferred(partial(_symbols, coordinates, VELOCITY_SUFFIX), n),
            parameters=parameters,
            parameter_values=ParameterValues(self.values, templates, N), mass=sp.eye(n),
            definitions=self._field("definitions", N * len(shape.definitions)),
            invariants=self._field("invariants", len(shape.invariants)),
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
        for section, entries in (("parameters", shape.indexed.items()),
                                 ("definitions", shape.definitions)):
            groups[section] = [(f"{section}.{name}{k}", shape.key_lines[(section, name)])
                               for name, _ in entries for k in range(1, N + 1)]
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
        indexed = {"parameters": tuple(shape.indexed),
                   "definitions": tuple(name for name, _ in shape.definitions)}
        for key, line in probe.items():
            group = _group_of(key, indexed)
            if group is None:
                out[key] = line
            elif group in groups:
                out.update(groups.pop(group))
        for rest in groups.values():
            out.update(rest)
        return out


def _group_of(key: str, indexed: dict[str, tuple[str, ...]]) -> str | None:
    """The group of expanded entries a field of the probe belongs to, or None
    (``indexed``: the names of the indexed parameters and definitions)."""
    if re.fullmatch(r"forces\.\w+", key):
        return "forces"
    for section, names in indexed.items():
        if names and re.fullmatch(rf"{section}\.(?:{'|'.join(map(re.escape, names))})\d+",
                                  key):
            return section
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
