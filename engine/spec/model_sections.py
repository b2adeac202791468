"""The sections of a spec that define the mechanical system, and its initial data.

``coordinates``, ``parameters`` (with ``--set`` overrides), ``definitions``, ``forces``,
``potential``, ``constraints``, ``invariants`` and ``initial``; ``mass`` has its own module,
:mod:`.mass_section`. Each reader takes the :class:`~cdyn.engine.spec.reader.SpecReader` and
what earlier sections declared, records its problems there and returns what it could read.
"""

from __future__ import annotations

import ast
import difflib
from collections import Counter
from dataclasses import dataclass, field

import sympy as sp

from cdyn.engine.errors import ExpressionError
from cdyn.engine.spec.expressions import MAX_NODES, parse_expression
from cdyn.engine.spec.reader import (
    NON_FINITE_WORDS,
    VELOCITY_SUFFIX,
    SpecReader,
    unknown_key_message,
    with_suggestion,
)
from cdyn.engine.spec.yaml_source import Node

#: Placeholder value of a parameter whose own value was refused: the parameter stays
#: declared, so the refusal is reported once and not again as an "undeclared name" in
#: every expression that uses it.
_REFUSED_PARAMETER_VALUE = sp.Integer(1)
#: Most nodes one definition may have with the definitions it names written out (the
#: limit of one expression): each definition is substituted into the ones that use it, so
#: a chain ``s[i]: s[i-1] + x[i]`` grows by two nodes a link.
MAX_DEFINITION_NODES = MAX_NODES
#: Most nodes all definitions together may have, each with the definitions it names
#: written out. Reading a definition costs in proportion to its written-out size, so a
#: chain of k links costs k^2 (at N = 5000, minutes; here about 2 s); a family ``r2[i]: x[i]**2 +
#: y[i]**2`` at N = 10,000 has 70,000.
MAX_DEFINITION_NODES_TOTAL = 100_000


@dataclass(frozen=True)
class InitialData:
    """Initial data as given in the spec (values are exact sympy numbers)."""

    q: dict[str, sp.Expr] = field(default_factory=dict)
    q_dot: dict[str, sp.Expr] = field(default_factory=dict)
    guess: dict[str, sp.Expr] = field(default_factory=dict)
    consistency: str = "project"
    tolerance: float = 1e-10


def read_coordinates(reader: SpecReader) -> list[str]:
    """`coordinates`: the required list of generalized coordinates."""
    node = reader.section("coordinates")
    if node is None:
        reader.fail_first("coordinates", "is required: list the generalized coordinates, "
                          "e.g. coordinates: [x1, x2]")
        return []
    names = []
    for i, (name, child) in enumerate(reader.name_list(node, "coordinates")):
        if reader.declare(name, "coordinate", f"coordinates[{i}]", child):
            names.append(name)
    if node.kind == "seq" and not node.items:
        reader.fail("coordinates", "must list at least one coordinate", node)
    return names


def read_parameters(reader: SpecReader, overrides: dict[str, str]
                    ) -> tuple[dict[str, sp.Symbol], dict[str, sp.Expr]]:
    """`parameters`: each a number or an expression of earlier parameters (and pi).

    A parameter named in ``overrides`` (``--set NAME=VALUE``) takes the override's value
    and is removed from ``overrides``; :func:`refuse_unused_overrides` reports the rest.

    Returns
    -------
    symbols : dict of str to sympy.Symbol
    values : dict of str to sympy.Expr
        Exact constant values (a parameter whose value was refused has no entry).
    """
    symbols: dict[str, sp.Symbol] = {}
    values: dict[str, sp.Expr] = {}
    node = reader.section("parameters")
    entries: list[tuple[str, Node | None]] = []
    if node is not None and reader.expect_map(node, "parameters", None):
        entries = list(node.items.items())
    known: dict[str, sp.Basic] = {}
    for name, child in entries:
        path = f"parameters.{name}"
        if not reader.declare(name, "parameter", path, child):
            continue
        symbols[name] = sp.Symbol(name, real=True)
        if name in overrides:
            value = _override_value(reader, name, overrides.pop(name), known)
        else:
            value = constant_expression(reader, child, path, known)
        if value is not None:
            values[name] = value
            known[name] = value
        else:
            known[name] = _REFUSED_PARAMETER_VALUE
    return symbols, values


def _override_value(reader: SpecReader, name: str, text: str, known: dict[str, sp.Basic]
                    ) -> sp.Expr | None:
    """The value of ``--set NAME=TEXT``: a constant expression of earlier parameters."""
    # `--set k=inf` (and overrides={"k": math.inf}, written as 'inf') is a value, not a
    # name: say that values are finite rather than "undeclared name 'inf'".
    if str(text).strip().lower().lstrip("+-").lstrip(".") in NON_FINITE_WORDS and \
            str(text).strip().lstrip("+-.") not in known:
        reader.fail(f"--set {name}", f"must be finite, got '{str(text).strip()}'")
        return None
    try:
        value = parse_expression(text, known)
    except ExpressionError as exc:
        reader.fail(f"--set {name}", with_suggestion(str(exc), known))
        return None
    if value.free_symbols:
        reader.fail(f"--set {name}", "must be a number or an expression of earlier parameters")
        return None
    return value


def refuse_unused_overrides(reader: SpecReader, overrides: dict[str, str]) -> None:
    """Report each ``--set`` override that names no parameter of the spec."""
    for name in overrides:
        known = [k for k, v in reader.declared.items() if v == "parameter"]
        hint = difflib.get_close_matches(name, known, n=1)
        extra = f" (did you mean '{hint[0]}'?)" if hint else (
            f"; parameters are: {', '.join(known)}" if known else "; the spec has none")
        reader.fail(f"--set {name}", f"no parameter named '{name}'{extra}")


def constant_expression(reader: SpecReader, node: Node, path: str,
                        known: dict[str, sp.Basic]) -> sp.Expr | None:
    """An expression of ``node`` that has no free symbols left, or None (recorded)."""
    value = reader.expression(node, path, known)
    if value is None:
        return None
    if value.free_symbols:
        names = ", ".join(sorted(str(s) for s in value.free_symbols))
        reader.fail(path, f"must be constant (uses {names})", node)
        return None
    return value


def read_definitions(reader: SpecReader, names: dict[str, sp.Basic]) -> dict[str, sp.Expr]:
    """`definitions`: named expressions; each may use ``names`` and the earlier ones."""
    node = reader.section("definitions")
    out: dict[str, sp.Expr] = {}
    if node is None or not reader.expect_map(node, "definitions", None):
        return out
    visible = dict(names)
    sizes: dict[str, int] = {}
    total = 0
    for name, child in node.items.items():
        path = f"definitions.{name}"
        if not reader.declare(name, "definition", path, child):
            continue
        # The size once written out, known before sympy builds it (which costs as much).
        size = _written_out_size(child, sizes)
        sizes[name] = size
        total += size
        if size > MAX_DEFINITION_NODES or total > MAX_DEFINITION_NODES_TOTAL:
            reader.fail(path, f"has {size} nodes with the definitions it names written out "
                        f"(at most {MAX_DEFINITION_NODES}; all definitions together at most "
                        f"{MAX_DEFINITION_NODES_TOTAL}, here {total}): a definition is "
                        "substituted into the ones that use it, so a chain of definitions "
                        "grows with each link", child)
            value = None
        else:
            value = reader.expression(child, path, visible)
        # A refused definition stays declared: the expressions that use it are not
        # refused again for an "undeclared name" (nor searched for a similar name).
        out[name] = value if value is not None else _REFUSED_PARAMETER_VALUE
        visible[name] = out[name]  # later expressions see the expression itself
    return out


def _written_out_size(node: Node, sizes: dict[str, int]) -> int:
    """The nodes of ``node``'s expression with each definition of ``sizes`` it names
    counted at its own (written-out) size; 1 for a number or an unreadable text (its
    reader refuses it)."""
    if node.kind != "scalar" or node.is_null:
        return 1
    try:
        tree = ast.parse(node.text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return 1
    return sum(sizes.get(n.id, 1) if isinstance(n, ast.Name) else 1
               for n in ast.walk(tree.body) if isinstance(n, ast.expr))


def read_forces(reader: SpecReader, names: dict[str, sp.Basic], coordinates: list[str]
                ) -> sp.Matrix:
    """`forces`: impressed forces, a list (one per coordinate) or a coordinate mapping.

    Returns
    -------
    sympy.Matrix, shape (n, 1)
        Zero where no force is given.
    """
    n = len(coordinates)
    Q = sp.zeros(n, 1)
    node = reader.section("forces")
    if node is None:
        return Q
    if node.kind == "seq":
        if len(node.items) != n:
            reader.fail("forces", f"needs {n} entries (one per coordinate: "
                        f"{', '.join(coordinates)}), got {len(node.items)}", node)
            return Q
        for i, child in enumerate(node.items):
            value = reader.expression(child, f"forces[{i}]", names)
            if value is not None:
                Q[i] = value
    elif node.kind == "map":
        for key, child in node.items.items():
            path = f"forces.{key}"
            reader.lines[path] = node.key_lines.get(key, child.line)
            if key not in coordinates:
                reader.fail(path, unknown_key_message(key, coordinates, what="coordinate"),
                            child)
                continue
            value = reader.expression(child, path, names)
            if value is not None:
                Q[coordinates.index(key)] = value
    else:
        reader.fail("forces", f"must be a list (one entry per coordinate) or a mapping "
                    f"coordinate: expression, got {node.describe()}", node)
    return Q


def read_potential(reader: SpecReader, names: dict[str, sp.Basic],
                   velocities: set[sp.Symbol]) -> sp.Expr | None:
    """`potential`: V(q, t), free of velocities; None when absent or refused."""
    node = reader.section("potential")
    if node is None:
        return None
    value = reader.expression(node, "potential", names)
    if value is None or not reader.no_velocities(value, velocities, "potential", node,
                                                 "the potential"):
        return None
    return value


def read_constraints(reader: SpecReader, names: dict[str, sp.Basic],
                     velocities: set[sp.Symbol]
                     ) -> tuple[list[sp.Expr], list[sp.Expr], list[str], list[str]]:
    """`constraints`: holonomic phi(q, t) = 0 and nonholonomic psi(q, q_dot, t) = 0.

    A "nonholonomic" constraint without velocities is treated as holonomic (with a
    warning); a holonomic one with velocities is refused.

    Returns
    -------
    holonomic, nonholonomic : list of sympy.Expr
    holonomic_names, nonholonomic_names : list of str
        The field each row was written as, the name problems use
        (``constraints.holonomic[2]``; an expanded family entry's
        ``constraints.holonomic[i=3]``); a velocity-free nonholonomic entry keeps its own.
    """
    rows: dict[str, list[sp.Expr]] = {"holonomic": [], "nonholonomic": []}
    row_names: dict[str, list[tuple[str, int]]] = {"holonomic": [], "nonholonomic": []}
    holonomic, nonholonomic = rows["holonomic"], rows["nonholonomic"]
    node = reader.section("constraints")
    if node is None or not reader.expect_map(node, "constraints",
                                                ("holonomic", "nonholonomic", "unilateral")):
        return holonomic, nonholonomic, [], []

    def add(kind: str, value: sp.Expr, entry_path: str, line: int) -> None:
        rows[kind].append(value)
        row_names[kind].append((reader.label(entry_path), line))

    for key in ("holonomic", "nonholonomic"):
        child = node.items.get(key)
        if child is None or child.is_null:
            continue
        path = f"constraints.{key}"
        if child.kind != "seq":
            reader.fail(path, f"must be a list of expressions, got {child.describe()}", child)
            continue
        for i, entry in enumerate(child.items):
            entry_path = f"{path}[{i}]"
            reader.lines[entry_path] = entry.line
            value = reader.expression(entry, entry_path, names)
            if value is None:
                continue
            if value == 0:
                reader.fail(entry_path, "constraint is identically zero", entry)
                continue
            if key == "holonomic":
                if reader.no_velocities(value, velocities, entry_path, entry,
                                        "holonomic constraints",
                                        "; list it under constraints.nonholonomic"):
                    add(key, value, entry_path, entry.line)
            elif not value.free_symbols & velocities:
                reader.warnings.append(
                    f"{reader.source}:{entry.line}: {reader.label(entry_path)}: contains no "
                    "velocities; "
                    "treated as holonomic")
                add("holonomic", value, entry_path, entry.line)
            else:
                add(key, value, entry_path, entry.line)
    return (holonomic, nonholonomic, _distinct(row_names["holonomic"]),
            _distinct(row_names["nonholonomic"]))


def _distinct(rows: list[tuple[str, int]]) -> list[str]:
    """The (name, line) of each row as distinct names. Rows of one name (two entries
    expanded over the same index, or the items of one entry, ``"x[i] - 1, y[i] - 2"``)
    are told apart by their line, ``(line 5)``, or where they share one, by their place
    among the rows of that name, ``(item 2)``."""
    lines: dict[str, list[int]] = {}
    for name, line in rows:
        lines.setdefault(name, []).append(line)
    seen: Counter = Counter()
    out = []
    for name, line in rows:
        seen[name] += 1
        group = lines[name]
        if len(group) == 1:
            out.append(name)
        elif len(set(group)) == len(group):
            out.append(f"{name} (line {line})")
        else:
            out.append(f"{name} (item {seen[name]})")
    return out


def read_misplaced_constraints(reader: SpecReader, names: dict[str, sp.Basic]) -> None:
    """Parse a top-level `holonomic:` / `nonholonomic:` list (refused as misplaced; it
    belongs under `constraints:`) so that the problems of its expressions are reported in
    the same pass, not only after the user has moved it."""
    for key in ("holonomic", "nonholonomic"):
        node = reader.root.items.get(key)
        if node is None or node.kind != "seq" or reader.section("constraints") is not None \
                and key in reader.section("constraints").items:
            continue
        for i, entry in enumerate(node.items):
            reader.expression(entry, f"{key}[{i}]", names)


def read_invariants(reader: SpecReader, names: dict[str, sp.Basic]) -> dict[str, sp.Expr]:
    """`invariants`: named expressions whose drift a run records."""
    out: dict[str, sp.Expr] = {}
    node = reader.section("invariants")
    if node is None or not reader.expect_map(node, "invariants", None):
        return out
    for name, child in node.items.items():
        path = f"invariants.{name}"
        if not reader.declare(name, "invariant", path, child):
            continue
        value = reader.expression(child, path, names)
        if value is not None:
            out[name] = value
    return out


def _value_map(reader: SpecReader, node: Node, path: str, allowed: dict[str, str],
               known: dict[str, sp.Basic]) -> dict[str, sp.Expr]:
    """A mapping of ``allowed`` names (name -> what it is) to constant expressions."""
    out: dict[str, sp.Expr] = {}
    if not reader.expect_map(node, path, None):
        return out
    for key, child in node.items.items():
        child_path = f"{path}.{key}"
        if key not in allowed:
            reader.fail(child_path, unknown_key_message(key, tuple(allowed), what=next(
                iter(allowed.values()), "name")), child)
            continue
        value = constant_expression(reader, child, child_path, known)
        if value is not None:
            out[key] = value
    return out


def read_initial(reader: SpecReader, coordinates: list[str],
                 parameter_values: dict[str, sp.Expr]) -> InitialData:
    """`initial`: q, q_dot and a guess (constants of parameters, after ``--set``),
    and how an inconsistent start is treated."""
    node = reader.section("initial")
    if node is None:
        return InitialData()
    allowed = ("q", "q_dot", "guess", "consistency", "tolerance")
    if not reader.expect_map(node, "initial", allowed):
        return InitialData()
    known: dict[str, sp.Basic] = dict(parameter_values)
    coords = {c: "coordinate" for c in coordinates}
    vels = {c + VELOCITY_SUFFIX: "velocity" for c in coordinates}
    result = {}
    for key, names in (("q", coords), ("q_dot", vels), ("guess", {**coords, **vels})):
        child = node.items.get(key)
        if child is None or child.is_null:
            result[key] = {}
            continue
        if key == "q_dot" and child.kind == "map":
            # Accept both `x1: 0.5` and `x1_dot: 0.5` under q_dot.
            for k in list(child.items):
                if k in coords:
                    child.items[k + VELOCITY_SUFFIX] = child.items.pop(k)
                    child.key_lines[k + VELOCITY_SUFFIX] = child.key_lines.get(k)
        result[key] = _value_map(reader, child, f"initial.{key}", names, known)
    consistency = "project"
    if (child := node.items.get("consistency")) is not None:
        value = reader.string(child, "initial.consistency")
        if value is not None and value not in ("project", "check"):
            reader.fail("initial.consistency", f"must be 'project' or 'check', got '{value}'",
                        child)
        elif value is not None:
            consistency = value
    tolerance = 1e-10
    if (child := node.items.get("tolerance")) is not None:
        value = reader.number(child, "initial.tolerance", positive=True)
        if value is not None:
            tolerance = value
    return InitialData(q=result["q"], q_dot=result["q_dot"], guess=result["guess"],
                       consistency=consistency, tolerance=tolerance)
