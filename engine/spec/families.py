"""Indexed families: a system of N bodies written once, expanded before the spec is read.

The `indices` section names index ranges (``i: 1..N``, ends are integer expressions of the
parameters, ``--set N=...`` applied; ``{range: 1..N, periodic: true}`` wraps subscripts
around). An entry that uses an index stands for one entry per index value:

- ``coordinates: ["x[i], y[i]"]`` declares the families x and y: x1, y1, x2, y2, ...
  (the items of one entry alternate); ``parameters``, ``definitions`` and ``invariants``
  keys such as ``m[i]`` declare families too;
- ``forces: {"y[i]": -g}``, ``initial.q: {"x[i]": "i*L"}``, ``equilibria.bounds`` keys
  name one member per index value;
- list entries (``constraints``, a diagonal ``mass``, a ``forces`` list) are repeated;
- ``for i in 2..N`` at the end of an entry (or key) gives its range instead;
- ``sum(EXPR for i in 1..N)``, neighbours ``x[i-1]`` and the `boundary` section
  (``x[0]: 0``: what a subscript outside the family's range stands for, read by
  :mod:`.family_boundary`) are rewritten by :mod:`.family_templates`.

:func:`expand_families` replaces the reader's tree by the expanded one, so every section
reader, the model and the compiled code see an ordinary spec; a problem in an expanded entry
is reported under the entry's name with its index values (``constraints.holonomic[i=7]``)
at the template's line. The parameters whose values the expansion wrote into the entries
(``N``) are recorded (``reader.index_parameters``): each of their values is another model.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from cdyn.engine.spec.family_boundary import read_boundary, warn_unused_boundary
from cdyn.engine.spec.family_sections import (
    DECLARING,
    declared_names,
    uses_families,
)
from cdyn.engine.spec.family_templates import (
    BoundaryEcho,
    Family,
    Scope,
    Template,
    TemplateError,
    box,
    integer,
    integer_range,
    names_in,
    parse_range,
    split_clauses,
    split_items,
)
from cdyn.engine.spec.model_sections import read_parameters
from cdyn.engine.spec.reader import (
    VELOCITY_SUFFIX,
    SpecReader,
    name_problem,
    unknown_key_message,
)
from cdyn.engine.spec.yaml_source import Node

#: Most values one index range may take. A family this size already makes a model whose
#: derivation and compilation take many minutes; a larger one is a typo in N.
MAX_FAMILY_SIZE = 10_000
#: Most entries the expansion of one spec may produce (all families and entries together),
#: so that a product of ranges (z[i, j] over 10,000 x 10,000) is refused before it is built.
MAX_EXPANDED_ENTRIES = 100_000
#: Most index combinations the entries' ``for`` clauses may visit, entries or not (twice
#: the most entries: an empty innermost clause inside two of 10,000 values makes no entry
#: after 10^8 visits).
MAX_INDEX_VISITS = 200_000
#: Most characters the expansion of one spec may write (all entries together; each is at
#: most one expression of 10,000). The chain at N = 10,000 writes 0.9 million in about
#: 2 s; ten thousand entries each a sum of a thousand terms would write 100 million,
#: whose writing and reading take hours: refused as soon as the text passes this.
MAX_EXPANDED_TEXT = 2_000_000
_DECLARATION_RE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_]*)\s*\[(.*)\]\s*$", re.DOTALL)
_WORD_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class Index:
    """A declared index: its values (both ends included) and whether it wraps around."""

    name: str
    values: range
    periodic: bool


def expand_families(reader: SpecReader, overrides: dict[str, str]) -> None:
    """Expand the indexed families of ``reader.root`` in place of the templates.

    Parameters
    ----------
    reader : SpecReader
        Its ``root`` is replaced by the expanded tree and its ``labels`` map each expanded
        entry's field to its name with index values; problems are recorded there.
    overrides : dict of str to str
        ``--set`` overrides (not consumed: the parameters section applies them).

    Raises
    ------
    SpecError
        At once, when the `indices`, `boundary` or a family declaration is refused (every
        other section depends on them).
    """
    if not uses_families(reader.root):
        return
    _Expansion(reader, overrides).run()


def _scalar(text: str, line: int) -> Node:
    return Node("scalar", line, text=text, tag="str", quoted=True)


def _binding_text(loops: list, bindings: dict[str, int]) -> str:
    return ", ".join(f"{name}={bindings[name]}" for name, _ in loops)


class _Expansion:
    """The expansion of one spec (see :func:`expand_families`)."""

    def __init__(self, reader: SpecReader, overrides: dict[str, str]):
        self.reader = reader
        self.root = reader.root
        scratch = SpecReader(reader.root, reader.source)
        _, values = read_parameters(scratch, dict(overrides))
        # Refused parameter values, reported with the expansion's problems when it stops
        # early (family keys such as m[i] are not names yet: theirs are not problems).
        self.parameter_problems = [p for p in scratch.problems if "[" not in p.field]
        self.scope = Scope(parameters=values, max_range=MAX_FAMILY_SIZE,
                           overridden=dict(overrides), reserved=declared_names(reader.root))
        self.indices: dict[str, Index] = {}
        self.budget = MAX_EXPANDED_ENTRIES
        self.visits = MAX_INDEX_VISITS
        self.text_budget = MAX_EXPANDED_TEXT
        self._templates: dict[tuple, Template] = {}
        self.coordinates: Node | None = None

    # --- the whole spec ---------------------------------------------------------------
    def run(self) -> None:
        reader, items = self.reader, dict(self.root.items)
        before = len(reader.problems)
        # Each stage needs the one before: stop at the first refusal, not at its echoes.
        # The entries do not need every boundary entry: a refused one is left out, and a
        # reference that would have reached it is not reported again (BoundaryEcho).
        for stage in (self._read_indices, self._declare_families):
            result = stage()
            if len(reader.problems) > before:
                reader.problems.extend(self.parameter_problems)
                reader.raise_problems()
            if stage == self._declare_families:
                self.coordinates = result
        self._read_boundary()
        if self.coordinates is not None:
            items["coordinates"] = self.coordinates
        for key in DECLARING:
            if key in items and items[key].kind == "map":
                items[key] = self._map(items[key], key)
        for key in ("potential", "kinetic_energy", "dissipation"):
            if key in items:
                try:
                    items[key] = self._value(items[key], key, {}, set())
                except TemplateError as exc:
                    self._fail(key, exc, items.pop(key))
        if "units" in items and items["units"].kind == "map":  # keys x[i]: one per member
            items["units"] = self._map(items["units"], "units", values=False)
        if "mass" in items and items["mass"].kind == "seq":
            items["mass"] = self._mass(items["mass"])
        if "forces" in items:
            forces = items["forces"]
            items["forces"] = self._map(forces, "forces") if forces.kind == "map" else (
                self._list(forces, "forces") if forces.kind == "seq" else forces)
        constraint_lists = ("holonomic", "nonholonomic", "unilateral")
        for key, subkeys, as_map in (("constraints", constraint_lists, False),
                                     ("initial", ("q", "q_dot", "guess"), True),
                                     ("equilibria", ("bounds",), True),
                                     ("simulate", ("atol",), True)):  # atol: {x[i]: ...}
            node = items.get(key)
            if node is None or node.kind != "map":
                continue
            sub = dict(node.items)
            for name in subkeys:
                child = sub.get(name)
                if child is not None and child.kind == ("map" if as_map else "seq"):
                    path = f"{key}.{name}"
                    sub[name] = self._map(child, path) if as_map else self._list(child, path)
            items[key] = Node("map", node.line, items=sub, key_lines=node.key_lines)
        reader.root = Node("map", self.root.line, items=items, key_lines=self.root.key_lines)
        warn_unused_boundary(reader, self.scope)
        reader.index_parameters.update(self.scope.index_parameters)

    def _range(self, ends, bindings: dict[str, int]) -> range:
        """The values of A..B; the parameters its ends name count as used (a chain's N
        may appear only in `indices: {i: 1..N}`)."""
        values = integer_range(ends, bindings, self.scope)
        self.reader.used.update(names_in(ends[0]) | names_in(ends[1]))
        return values

    # --- indices, families, boundary ---------------------------------------------------
    def _read_indices(self) -> None:
        node = self.reader.section("indices")
        if node is None or not self.reader.expect_map(node, "indices", None):
            return
        for name, child in node.items.items():
            path = f"indices.{name}"
            problem = name_problem(name) or self.scope.index_name_problem(name)
            if problem:
                self.reader.fail(path, problem, child)
                continue
            periodic, text = False, child
            if child.kind == "map":
                for key in child.items:
                    if key not in ("range", "periodic"):
                        self.reader.fail(f"{path}.{key}", unknown_key_message(
                            key, ("range", "periodic")), child.items[key])
                text = child.items.get("range")
                flag = child.items.get("periodic")
                if flag is not None:
                    periodic = flag.tag == "bool" and flag.text.lower() in ("true", "yes", "on")
                    if flag.tag != "bool":
                        self.reader.fail(f"{path}.periodic", "must be true or false", flag)
            if text is None or text.kind != "scalar":
                self.reader.fail(path, "must be a range A..B (e.g. 1..N) or a mapping "
                                 "{range: A..B, periodic: true}", child)
                continue
            try:
                ends = parse_range(text.text)
                values = self._range(ends, {})
            except TemplateError as exc:
                self.reader.fail(path, str(exc), text)
                continue
            # Here, or the knock-on "no coordinates" hides the cause.
            if not values:
                self.reader.fail(path, ("a periodic index needs at least one value: "
                                        if periodic else "") + self._empty(text.text, ends),
                                 text)
            self.indices[name] = Index(name, values, periodic)
            self.scope.index_names.add(name)

    def _empty(self, text: str, ends) -> str:
        """Why the range ``text`` is empty: its ends' values and the parameters (and
        ``--set`` overrides) they come from."""
        lo, hi = (integer(e, {}, self.scope) for e in ends)
        given = [f"{n} = {self.scope.parameters[n]}" + (
            f" (--set {n}={self.scope.overridden[n]})" if n in self.scope.overridden else "")
            for n in sorted(names_in(ends[0]) | names_in(ends[1])) if n in self.scope.parameters]
        return (f"the range {text.strip()} is {lo}..{hi}, empty (its end is below its start)"
                + (f" at {', '.join(given)}" if given else ""))

    def _family(self, text: str, kind: str, clauses: list, path: str, node: Node
                ) -> Family | None:
        """The family that ``name[i, j]`` declares (ranges from ``clauses`` or `indices`)."""
        match = _DECLARATION_RE.match(text)
        if match is None:
            self.reader.fail(path, f"expected NAME[i] (a family over declared indices), got "
                             f"'{text}'", node)
            return None
        name, subscripts = match.group(1), [s.strip() for s in split_items(match.group(2))]
        local = dict(clauses)
        ranges, periodic = [], []
        for s in subscripts:
            try:
                if s in local:
                    values = self._range(parse_range(local[s]), {})
                elif s in self.indices:
                    values = self.indices[s].values
                else:
                    raise TemplateError(f"unknown index '{s}' in {text} (declare it under "
                                        f"indices, or add 'for {s} in A..B')")
            except TemplateError as exc:
                self.reader.fail(path, str(exc), node)
                return None
            if values and values.start < 0:
                self.reader.fail(path, f"family subscripts must be 0 or more, {s} starts "
                                 f"at {values.start}", node)
                return None
            ranges.append((values.start, values.stop - 1))
            periodic.append(s not in local and s in self.indices and self.indices[s].periodic)
        problem = name_problem(name) or ("the same index twice" if len(set(subscripts)) <
                                         len(subscripts) else None) or (
            f"'{name}' is already a {self.scope.families[name].kind} family"
            if name in self.scope.families else None)
        if problem:
            self.reader.fail(path, problem, node)
            return None
        family = Family(name, kind, tuple(ranges), tuple(periodic))
        self.scope.families[name] = family
        return family

    def _declare_families(self) -> Node | None:
        """Declare every family (so references do not depend on order); return the
        expanded `coordinates` (None when it has no templates)."""
        for section, kind in DECLARING.items():
            node = self.root.items.get(section)
            if node is None or node.kind != "map":
                continue
            for key, child in node.items.items():
                if "[" in key:
                    body, clauses = self._clauses(key, f"{section}.{key}", child)
                    if body is not None:
                        self._family(body, kind, clauses, f"{section}.{key}", child)
        node = self.root.items.get("coordinates")
        if node is None or node.kind != "seq" or not any(
                c.kind == "scalar" and "[" in c.text for c in node.items):
            return None
        out: list[Node] = []
        for k, entry in enumerate(node.items):
            if entry.kind != "scalar" or "[" not in entry.text:
                self._relabel(f"coordinates[{len(out)}]", f"coordinates[{k}]")
                out.append(entry)
                continue
            body, clauses = self._clauses(entry.text, f"coordinates[{k}]", entry)
            if body is None:
                continue
            families = [self._family(item, "coordinate", clauses, f"coordinates[{k}]", entry)
                        for item in split_items(body)]
            if None in families:
                continue
            shape = families[0].ranges
            if any(f.ranges != shape for f in families):
                self.reader.fail(f"coordinates[{k}]", "the families of one entry must have "
                                 "the same ranges (write them as separate entries)", entry)
                continue
            for values in box(shape):
                for family in families:
                    self._spend(f"coordinates[{k}]", entry)
                    self._relabel(f"coordinates[{len(out)}]",
                                  f"coordinates.{family.name}[{', '.join(map(str, values))}]")
                    out.append(_scalar(family.member(values), entry.line))
        return Node("seq", node.line, items=out)

    def _read_boundary(self) -> None:
        read_boundary(self.reader, self.scope, set(self.indices), self.coordinates)

    # --- entries ------------------------------------------------------------------------
    def _clauses(self, text: str, path: str, node: Node) -> tuple[str | None, list]:
        try:
            body, clauses = split_clauses(text)
        except TemplateError as exc:
            self.reader.fail(path, str(exc), node)
            return None, []
        for name, _ in clauses:
            problem = name_problem(name) or self.scope.index_name_problem(name)
            if problem:
                self.reader.fail(path, problem, node)
                return None, []
        return body, clauses

    def _own_clauses(self, text: str) -> tuple[str, list]:
        """:func:`split_clauses`, refusing an index named like a declared name."""
        body, clauses = split_clauses(text)
        for name, _ in clauses:
            problem = self.scope.index_name_problem(name)
            if problem:
                raise TemplateError(f"the index {problem} (an index would replace it by "
                                    "numbers): choose another index name")
        return body, clauses

    def _template(self, text: str, local: set[str]) -> Template:
        key = (text, frozenset(local))
        if key not in self._templates:
            self._templates[key] = Template(text, set(self.indices) | local, self.scope)
        return self._templates[key]

    def _loops(self, templates: list[Template], clauses: list) -> list:
        """(index, values or range ends) in loop order: the declared indices an entry uses
        (in `indices` order), then its own clauses (in written order)."""
        free = set().union(*(t.free for t in templates))
        named = {name for name, _ in clauses}
        loops: list = [(n, i.values) for n, i in self.indices.items()
                       if n in free and n not in named]
        return loops + [(name, parse_range(text)) for name, text in clauses]

    def _bindings(self, loops: list, k: int = 0, bindings: dict | None = None):
        bindings = {} if bindings is None else bindings
        if k == len(loops):
            yield dict(bindings)
            return
        name, source = loops[k]
        values = source if isinstance(source, range) else self._range(source, bindings)
        for value in values:
            self.visits -= 1
            if self.visits < 0:
                raise TemplateError(f"the families' for clauses visit more than "
                                    f"{MAX_INDEX_VISITS} combinations of index values")
            bindings[name] = value
            yield from self._bindings(loops, k + 1, bindings)
        bindings.pop(name, None)

    def _spend(self, path: str, node: Node) -> None:
        self.budget -= 1
        if self.budget < 0:
            self.reader.fail(path, f"the families expand into more than "
                             f"{MAX_EXPANDED_ENTRIES} entries", node)
            self.reader.raise_problems()

    def _render(self, template: Template, bindings: dict, path: str, node: Node) -> str:
        """``template`` rendered, its text charged to the spec's :data:`MAX_EXPANDED_TEXT`."""
        text = template.render(bindings, self.scope)
        self.text_budget -= len(text)
        if self.text_budget < 0:
            self.reader.fail(path, f"the families expand into more than "
                             f"{MAX_EXPANDED_TEXT} characters", node)
            self.reader.raise_problems()
        return text

    def _fail(self, path: str, exc: TemplateError, node: Node) -> None:
        """Record an entry's refusal, unless it only echoes a refused boundary entry."""
        if not isinstance(exc, BoundaryEcho):
            self.reader.fail(path, str(exc), node)

    def _relabel(self, positional: str, label: str) -> None:
        if positional != label:
            self.reader.labels[positional] = label

    def _needs_rewrite(self, text: str, local: set[str]) -> bool:
        """Whether ``text`` is a template: a subscript, a sum, a for clause or an index
        (a range ``..`` only follows ``for``; alone, it is the expression parser's)."""
        return "[" in text or bool(
            set(_WORD_RE.findall(text)) & (set(self.indices) | local | {"sum", "for"}))

    def _value(self, node: Node, path: str, bindings: dict, local: set[str]) -> Node:
        """``node`` (a scalar, or a list of them) rendered for ``bindings``."""
        if node.kind == "seq":
            return Node("seq", node.line, items=[self._value(c, path, bindings, local)
                                                 for c in node.items])
        if node.kind != "scalar" or node.is_null or not self._needs_rewrite(node.text, local):
            return node
        template = self._template(node.text, local)
        return _scalar(self._render(template, bindings, path, node), node.line)

    def _list(self, node: Node, path: str) -> Node:
        """A list whose entries may be templates: each stands for one entry per value."""
        out: list[Node] = []
        for k, entry in enumerate(node.items):
            if entry.kind != "scalar" or entry.is_null or not self._needs_rewrite(entry.text,
                                                                                  set()):
                self._relabel(f"{path}[{len(out)}]", f"{path}[{k}]")
                out.append(entry)
                continue
            label = f"{path}[{k}]"
            try:
                body, clauses = self._own_clauses(entry.text)
                local = {name for name, _ in clauses}
                templates = [self._template(item, local) for item in split_items(body)]
                loops = self._loops(templates, clauses)
                for bindings in self._bindings(loops):
                    if loops:
                        label = f"{path}[{_binding_text(loops, bindings)}]"
                    for template in templates:
                        self._spend(label, entry)
                        text = self._render(template, bindings, label, entry)
                        self._relabel(f"{path}[{len(out)}]", label)
                        out.append(_scalar(text, entry.line))
            except TemplateError as exc:
                self._fail(label, exc, entry)
        return Node("seq", node.line, items=out)

    def _mass(self, node: Node) -> Node:
        """A diagonal mass list expands like any list; a full matrix's entries are only
        rewritten (x[3], sums), one by one."""
        if not all(r.kind == "seq" for r in node.items) or not node.items:
            return self._list(node, "mass")
        rows = []
        for i, row in enumerate(node.items):
            entries = []
            for j, entry in enumerate(row.items):
                try:
                    entries.append(self._value(entry, f"mass[{i}][{j}]", {}, set()))
                except TemplateError as exc:
                    self._fail(f"mass[{i}][{j}]", exc, entry)
                    entries.append(entry)
            rows.append(Node("seq", row.line, items=entries))
        return Node("seq", node.line, items=rows)

    def _map(self, node: Node, path: str, values: bool = True) -> Node:
        """A mapping whose keys may name family members (``y[i]``, one key per value) and
        whose values may be templates (``values``; else they are copied as written, as
        the unit texts of `units`)."""
        items: dict[str, Node] = {}
        key_lines: dict[str, int] = {}
        for key, child in node.items.items():
            line = node.key_lines.get(key, child.line)
            if not self._needs_rewrite(key, set()):
                try:
                    items[key] = self._value(child, f"{path}.{key}", {}, set()) \
                        if values else child
                except TemplateError as exc:
                    self._fail(f"{path}.{key}", exc, child)
                    continue
                key_lines[key] = line
                continue
            label = f"{path}.{key}"
            try:
                body, clauses = self._own_clauses(key)
                local = {name for name, _ in clauses}
                template = self._template(body, local)
                if not template.is_one_member():
                    raise TemplateError(f"a key is one family member such as x[i], got '{key}'")
                member = template.pieces[0][2]
                family = member.family.name + (VELOCITY_SUFFIX if member.velocity else "")
                loops = self._loops([template], clauses)
                for bindings in self._bindings(loops):
                    label = f"{path}.{family}[{_binding_text(loops, bindings)}]"
                    self._spend(label, child)
                    name = template.render(bindings, self.scope)
                    if name.startswith("("):
                        raise TemplateError(f"{name} is a boundary value, not a member of "
                                            f"{family}")
                    if name in items:
                        raise TemplateError(f"'{name}' is given twice (first on line "
                                            f"{key_lines[name]})")
                    items[name] = self._value(child, label, bindings, local) \
                        if values else child
                    key_lines[name] = line
                    self._relabel(f"{path}.{name}", label)
            except TemplateError as exc:
                self._fail(label, exc, child)
        return Node("map", node.line, items=items, key_lines=key_lines)

