"""The `boundary` section of indexed families: what a subscript outside a family's range
stands for (``x[0]: 0``, ``z[0, j]: j/N``), read for :mod:`.families`.

Each entry becomes a :class:`~.family_templates.BoundaryRule`. Two checks belong to the
entry itself, not to the entries whose references reach it:

- a name in its value that nothing declares is refused at the boundary entry's line (the
  expanded constraint that reaches it would otherwise take the blame, at its own line);
- an entry that no reference reaches (``x[99]`` of a chain whose templates reach only
  ``x[0]``) is a warning after the expansion: it changes nothing in the model, and is
  most likely a misspelt or left-over key. It is not refused: whether a reference
  reaches it can depend on the parameters (``x[N+2]`` reached from ``x[i+2]`` only by
  some templates), and an unreached value is harmless.
"""

from __future__ import annotations

import ast
import difflib
import re

from cdyn.engine.spec.expressions import CONSTANTS
from cdyn.engine.spec.family_templates import (
    BoundaryRule,
    Family,
    Scope,
    Template,
    TemplateError,
    integer,
    parse_tree,
    split_items,
)
from cdyn.engine.spec.reader import SUGGESTION_CUTOFF, VELOCITY_SUFFIX, SpecReader
from cdyn.engine.spec.yaml_source import Node

_DECLARATION_RE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_]*)\s*\[(.*)\]\s*$", re.DOTALL)
_MEMBER_TAIL_RE = re.compile(r"^\d+(_\d+)*$")


def read_boundary(reader: SpecReader, scope: Scope, indices: set[str],
                  coordinates: Node | None) -> None:
    """Read the `boundary` section into ``scope.boundary`` (problems recorded in ``reader``).

    Parameters
    ----------
    reader : SpecReader
    scope : Scope
        With every family declared; its ``boundary`` rules are added here.
    indices : set of str
        The declared index names (a value may use them where a key's bare name binds them).
    coordinates : Node or None
        The expanded `coordinates` list (None: the spec's own, which has no templates).
    """
    node = reader.section("boundary")
    if node is None or not reader.expect_map(node, "boundary", None):
        return
    declared = _declared_names(reader, coordinates)
    for key, child in node.items.items():
        path = f"boundary.{key}"
        match = _DECLARATION_RE.match(key)
        family = scope.families.get(match.group(1)) if match else None
        base = match.group(1)[:-len(VELOCITY_SUFFIX)] if match and match.group(
            1).endswith(VELOCITY_SUFFIX) else None
        if family is None and base in scope.families:
            scope.refused_boundary.add(base)
            reader.fail(path, f"the velocity of a boundary value follows from the value of "
                        f"{base}[{match.group(2)}] (its time derivative): give only "
                        f"{base}[{match.group(2)}]", child)
            continue
        if family is None:
            reader.fail(path, "keys are family members such as x[0] or z[0, j] "
                        "(of a family declared with [i])", child)
            continue
        fixed, wild = [], []
        try:
            for s in split_items(match.group(2)):
                tree = parse_tree(s)
                if isinstance(tree, ast.Name) and tree.id not in scope.parameters:
                    fixed.append(None)
                    wild.append(tree.id)
                else:
                    fixed.append(integer(tree, {}, scope))
                    wild.append(None)
            if len(fixed) != len(family.ranges):
                raise TemplateError(f"{family.name} has {len(family.ranges)} subscript(s)")
            if None not in fixed and family.locate(tuple(fixed)) is not None:
                raise TemplateError(f"{key} is inside the range of {family.name} "
                                    f"({family.describe_range()}): boundary values are "
                                    "for subscripts outside it")
            clash = scope.reserved.get(family.member(tuple(fixed))) \
                if None not in fixed and min(fixed) >= 0 else None
            if clash:
                raise TemplateError(f"'{family.member(tuple(fixed))}' is a {clash}, and "
                                    f"{key.strip()} would be another value under the same "
                                    "name: rename one of them")
            if child.kind != "scalar" or child.is_null:
                raise TemplateError(f"must be an expression, got {child.describe()}")
            bound = indices | {w for w in wild if w}
            value = Template(child.text, bound, scope)
            if declared is not None:
                _check_names(child.text, bound, declared, scope)
        except TemplateError as exc:
            scope.refused_boundary.add(family.name)
            reader.fail(path, str(exc), child)
            continue
        scope.boundary.setdefault(family.name, []).append(
            BoundaryRule(tuple(fixed), tuple(wild), value, path))


def warn_unused_boundary(reader: SpecReader, scope: Scope) -> None:
    """A warning for each boundary entry that no reference reached (after the expansion)."""
    node = reader.root.items.get("boundary")
    lines = node.key_lines if node is not None and node.kind == "map" else {}
    for rules in scope.boundary.values():
        for rule in rules:
            if rule.key in scope.boundary_used:
                continue
            key = rule.key[len("boundary."):]
            line = lines.get(key)
            where = f"{reader.source}:{line}" if line is not None else reader.source
            reader.warnings.append(
                f"{where}: {rule.key}: no reference reaches {key.strip()} at these parameter "
                "values (no template leaves the family's range there), so it has no "
                "effect: remove it, or check its subscripts")


def _declared_names(reader: SpecReader, coordinates: Node | None) -> set[str] | None:
    """Every name a boundary value may use besides indices and family members: the
    coordinates and their velocities, the scalar parameters and definitions, t and the
    constants. None when a section it depends on is malformed (its own problem is
    reported by its reader; a boundary value is then not blamed for it)."""
    root = reader.root.items
    coordinates = coordinates if coordinates is not None else root.get("coordinates")
    if coordinates is None or coordinates.kind != "seq":
        return None
    names = {"t", *CONSTANTS}
    for entry in coordinates.items:
        if entry.kind != "scalar":
            return None
        names.update((entry.text, entry.text + VELOCITY_SUFFIX))
    for section in ("parameters", "definitions"):
        node = root.get(section)
        if node is None or node.is_null:
            continue
        if node.kind != "map":
            return None
        names.update(k for k in node.items if "[" not in k)
    return names


def _check_names(text: str, bound: set[str], declared: set[str], scope: Scope) -> None:
    """Refuse the first name of ``text`` that is not declared (function names, indices,
    names bound by its sums and family subscripts are not checked here)."""
    tree = parse_tree(text)
    skip: set[int] = set()
    local = set(bound)
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript):
            skip.update(id(n) for n in ast.walk(node))
        elif isinstance(node, ast.Call):
            skip.add(id(node.func))
        elif isinstance(node, ast.comprehension):
            local.update(n.id for n in ast.walk(node.target) if isinstance(n, ast.Name))
    for node in ast.walk(tree):
        if not isinstance(node, ast.Name) or id(node) in skip or node.id in local:
            continue
        if node.id in declared or _is_member(node.id, scope):
            continue
        hint = difflib.get_close_matches(node.id, sorted(declared), n=1,
                                         cutoff=SUGGESTION_CUTOFF)
        raise TemplateError(f"undeclared name '{node.id}' in the boundary value"
                            + (f"; did you mean '{hint[0]}'?" if hint else ""))


def _is_member(name: str, scope: Scope) -> bool:
    """Whether ``name`` is a member of a declared family written out (``theta2``)."""
    for family in scope.families.values():
        stem = name[len(family.name):]
        if family.kind == "coordinate" and stem.endswith(VELOCITY_SUFFIX):
            stem = stem[:-len(VELOCITY_SUFFIX)]
        if name.startswith(family.name) and _MEMBER_TAIL_RE.match(stem) and \
                _located(family, tuple(int(v) for v in stem.split("_"))):
            return True
    return False


def _located(family: Family, values: tuple[int, ...]) -> bool:
    return len(values) == len(family.ranges) and all(
        lo <= v <= hi for v, (lo, hi) in zip(values, family.ranges, strict=True))
