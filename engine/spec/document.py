"""The spec language, version 1: validation of a composed YAML tree into a :class:`Spec`.

Every problem is collected (with its field and YAML line) and reported together in one
:class:`~cdyn.engine.errors.SpecError`. Expressions are parsed by
:mod:`cdyn.engine.spec.expressions`; nothing in a spec is executed.
"""

from __future__ import annotations

import difflib
import keyword
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from cdyn.engine.errors import ExpressionError, Problem, SpecError
from cdyn.engine.spec.expressions import CONSTANTS, FUNCTIONS, parse_expression
from cdyn.engine.spec.options import (
    BACKEND_NAMES,
    FORMULATION_NAMES,
    METHOD_NAMES,
    OUTPUT_EXTRAS,
    OutputOptions,
    SimulateOptions,
)
from cdyn.engine.spec.yaml_source import Node, parse_spec_text, read_spec_file

SPEC_VERSION = 1
TOP_LEVEL_KEYS = (
    "cdyn", "name", "description", "coordinates", "parameters", "definitions", "mass",
    "forces", "potential", "constraints", "invariants", "initial", "simulate", "output",
    "equilibria", "reference", "workprecision", "sweep",
)
#: The invariant added when a potential is given.
ENERGY = "energy"

#: Bounds on work asked for by numbers in a spec (issue #9: each was a hang, a MemoryError
#: or an internal error).
MAX_SAMPLES = 10_000_000
MAX_STEPS_LIMIT = 10**12
MAX_STARTS = 100_000
MAX_SYMBOLIC_TIMEOUT = 86_400.0
MAX_BOUND = 1e100
MAX_REPEAT = 1_000
#: Most tolerances one work-precision study may have.
MAX_TOLERANCES = 200

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_NUMBER_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_RESERVED = {"t", *CONSTANTS, *FUNCTIONS}
VELOCITY_SUFFIX = "_dot"


@dataclass(frozen=True)
class InitialData:
    """Initial data as given in the spec (values are exact sympy numbers)."""

    q: dict[str, sp.Expr] = field(default_factory=dict)
    q_dot: dict[str, sp.Expr] = field(default_factory=dict)
    guess: dict[str, sp.Expr] = field(default_factory=dict)
    consistency: str = "project"
    tolerance: float = 1e-10


@dataclass(frozen=True)
class Spec:
    """A validated spec: names, sympy expressions and options.

    Attributes
    ----------
    q, q_dot : tuple of sympy.Symbol, length n
        Coordinates and their velocities (``x1`` and ``x1_dot``); all real.
    t : sympy.Symbol
    parameters : dict of str to sympy.Symbol
        Parameters stay symbolic in the model; ``parameter_values`` holds their values.
    mass : sympy.Matrix, shape (n, n)
    forces : sympy.Matrix, shape (n, 1)
        Impressed forces as written (without the potential's contribution).
    potential : sympy.Expr or None
    holonomic, nonholonomic : tuple of sympy.Expr
        phi(q, t) and psi(q, q_dot, t).
    invariants : dict of str to sympy.Expr
    lines : dict of str to int
        YAML line of each field, for messages raised after validation.
    """

    source: str
    text: str
    name: str
    description: str
    coordinates: tuple[str, ...]
    q: tuple[sp.Symbol, ...]
    q_dot: tuple[sp.Symbol, ...]
    t: sp.Symbol
    parameters: dict[str, sp.Symbol]
    parameter_values: dict[str, sp.Expr]
    definitions: dict[str, sp.Expr]
    mass: sp.Matrix
    mass_kind: str
    forces: sp.Matrix
    potential: sp.Expr | None
    holonomic: tuple[sp.Expr, ...]
    nonholonomic: tuple[sp.Expr, ...]
    invariants: dict[str, sp.Expr]
    initial: InitialData
    simulate: SimulateOptions
    output: OutputOptions
    equilibria: dict
    lines: dict[str, int]
    reference: dict = field(default_factory=dict)
    workprecision: dict = field(default_factory=dict)
    sweep: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def parameter_floats(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.parameter_values.items()}

    def parameter_substitution(self) -> dict[sp.Symbol, sp.Expr]:
        """Map each parameter symbol to its (exact) value."""
        return {self.parameters[k]: v for k, v in self.parameter_values.items()}

    def problem(self, field_name: str, message: str) -> SpecError:
        """A SpecError about one field, located at the field's YAML line when known."""
        line = self.lines.get(field_name)
        if line is None:
            head = field_name.split("[")[0].split(".")[0]
            line = self.lines.get(head)
        return SpecError(self.source, [Problem(field_name, message, line)])


def load_spec(path: str | Path, overrides: dict[str, str] | None = None) -> Spec:
    """Read, validate and parse a spec file.

    Parameters
    ----------
    path : str or Path
    overrides : dict of str to str, optional
        ``--set NAME=VALUE`` parameter overrides (values are expressions).

    Raises
    ------
    SpecError
        Listing every problem found.
    """
    path = Path(path)
    text, root = read_spec_file(path)
    return build_spec(root, text, str(path), path.stem, overrides)


def load_spec_text(text: str, source: str = "<spec>", overrides: dict[str, str] | None = None,
                   default_name: str = "spec") -> Spec:
    """Like :func:`load_spec` for YAML text (used by tests and batch tools)."""
    text, root = parse_spec_text(text, source)
    return build_spec(root, text, source, default_name, overrides)


def build_spec(root: Node, text: str, source: str, default_name: str,
               overrides: dict[str, str] | None = None) -> Spec:
    return _SpecBuilder(root, text, source, default_name, overrides or {}).build()


class _SpecBuilder:
    """Walks the YAML tree once, collecting problems instead of stopping at the first."""

    def __init__(self, root: Node, text: str, source: str, default_name: str,
                 overrides: dict[str, str]):
        self.root = root
        self.text = text
        self.source = source
        self.default_name = default_name
        self.overrides = dict(overrides)
        self.problems: list[Problem] = []
        self.warnings: list[str] = []
        self.lines: dict[str, int] = {}
        self.names: dict[str, sp.Basic] = {}  # every name an expression may use
        self.declared: dict[str, str] = {}  # name -> what declared it
        self.t = sp.Symbol("t", real=True)

    # --- problem helpers --------------------------------------------------------------
    def fail(self, field_name: str, message: str, node: Node | None = None) -> None:
        line = node.line if node is not None else self.lines.get(field_name)
        self.problems.append(Problem(field_name, message, line))

    def section(self, key: str) -> Node | None:
        node = self.root.items.get(key)
        if node is not None:
            self.lines[key] = self.root.key_lines.get(key, node.line)
        if node is None or node.is_null:
            return None
        return node

    def expect_map(self, node: Node, field_name: str, allowed: tuple[str, ...] | None) -> bool:
        if node.kind != "map":
            self.fail(field_name, f"must be a mapping, got {node.describe()}", node)
            return False
        for key, child in node.items.items():
            path = f"{field_name}.{key}"
            self.lines[path] = node.key_lines.get(key, child.line)
            if allowed is not None and key not in allowed:
                self.fail(path, _unknown_key_message(key, allowed), child)
        return True

    # --- scalar readers ---------------------------------------------------------------
    def number(self, node: Node, field_name: str, *, positive: bool = False,
               integer: bool = False) -> float | None:
        if node.kind != "scalar" or node.tag in ("null", "bool"):
            self.fail(field_name, f"must be a number, got {node.describe()}", node)
            return None
        text = node.text.strip()
        if node.tag == "float" and text.lower().lstrip("+-") in (".nan", ".inf"):
            self.fail(field_name, f"must be finite, got '{text}'", node)  # issue #9
            return None
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            self.fail(field_name, f"must be {kind}, got '{_clip(text)}'", node)
            return None
        if not math.isfinite(value):
            self.fail(field_name, "must be finite", node)
            return None
        if positive and value <= 0:
            self.fail(field_name, f"must be positive, got {text}", node)
            return None
        return value

    def numbers(self, items: dict, section: str, keys: tuple[str, ...], out: dict, *,
                positive: bool = False, integer: bool = False, prefix: str = "") -> None:
        """Read ``section.key`` numbers present in ``items`` into ``out[prefix + key]``."""
        for key in keys:
            if key in items:
                v = self.number(items[key], f"{section}.{key}", positive=positive,
                                integer=integer)
                if v is not None:
                    out[prefix + key] = int(v) if integer else v

    def _at_most(self, items: dict, field_name: str, out: dict, key: str, limit) -> None:
        """Refuse ``out[key]`` above ``limit`` (and drop it), at the field's line."""
        if key in out and out[key] > limit:
            self.fail(field_name, f"must be at most {limit:g}", items[field_name.split(".")[-1]])
            del out[key]

    def string(self, node: Node, field_name: str) -> str | None:
        if node.kind != "scalar" or node.tag in ("null",):
            self.fail(field_name, f"must be a string, got {node.describe()}", node)
            return None
        return node.text

    def expression(self, node: Node, field_name: str, names: dict[str, sp.Basic]
                   ) -> sp.Expr | None:
        if node.kind == "scalar" and _NUMBER_RE.match(node.text.strip()):
            # A number is read from its text (YAML 1.1 would make 010 octal, 1e-10 a string).
            # It must fit a double (issue #9: 1e999999999 made sympy build 10**999999999,
            # and a 5,000-digit integer hit Python's int-from-text limit).
            text = node.text.strip()
            if len(text) > 400 or not math.isfinite(float(text)) or (
                    float(text) == 0 and re.search(r"[1-9]", text.split("e")[0].split("E")[0])):
                self.fail(field_name, "number is too large or too small (beyond the range of "
                          "a double)", node)
                return None
            return sp.Integer(int(text)) if re.fullmatch(r"[+-]?\d+", text) else \
                sp.Rational(text)
        if node.kind == "scalar" and node.tag == "float" and not node.quoted and \
                node.text.strip().lower().lstrip("+-") in (".nan", ".inf"):
            self.fail(field_name, f"must be finite, got '{node.text}'", node)  # .nan, .inf
            return None
        if node.kind != "scalar":
            self.fail(field_name, f"must be an expression, got {node.describe()}", node)
            return None
        if node.tag == "null":
            self.fail(field_name, "must be an expression, got null", node)
            return None
        if node.tag == "bool" and not node.quoted:
            self.fail(field_name, f"must be an expression, got the boolean '{node.text}' "
                      "(YAML reads yes/no/on/off as booleans; quote it)", node)
            return None
        try:
            return parse_expression(node.text, names)
        except ExpressionError as exc:
            self.fail(field_name, str(exc), node)
            return None

    def name_list(self, node: Node, field_name: str) -> list[tuple[str, Node]]:
        if node.kind != "seq":
            self.fail(field_name, f"must be a list of names, got {node.describe()}", node)
            return []
        out = []
        for i, child in enumerate(node.items):
            path = f"{field_name}[{i}]"
            if child.kind != "scalar" or child.tag not in ("str",):
                self.fail(path, f"must be a name, got {child.describe()}"
                          + (" (YAML reads yes/no/on/off as booleans)" if child.tag == "bool"
                             else ""), child)
                continue
            out.append((child.text, child))
        return out

    def declare(self, name: str, what: str, field_name: str, node: Node) -> bool:
        problem = _name_problem(name)
        if problem:
            self.fail(field_name, problem, node)
            return False
        if name in self.declared:
            self.fail(field_name, f"'{name}' is already declared as a {self.declared[name]}", node)
            return False
        self.declared[name] = what
        return True

    # --- the sections -----------------------------------------------------------------
    def build(self) -> Spec:
        root = self.root
        if root.kind != "map":
            raise SpecError(self.source, [Problem(
                "spec", f"must be a mapping of sections, got {root.describe()}", root.line)])
        for key, node in root.items.items():
            self.lines[key] = root.key_lines.get(key, node.line)
            if key not in TOP_LEVEL_KEYS:
                self.fail(key, _unknown_key_message(key, TOP_LEVEL_KEYS), node)

        self._version()
        name = self._name()
        description = ""
        if (node := self.section("description")) is not None:
            description = self.string(node, "description") or ""

        coordinates = self._coordinates()
        q = tuple(sp.Symbol(c, real=True) for c in coordinates)
        q_dot = tuple(sp.Symbol(c + VELOCITY_SUFFIX, real=True) for c in coordinates)
        self.q_names = dict(zip(coordinates, q, strict=True))
        self.v_names = {c + VELOCITY_SUFFIX: v for c, v in zip(coordinates, q_dot, strict=True)}
        parameters, parameter_values = self._parameters()
        self.names.update(self.q_names)
        self.names.update(self.v_names)
        self.names.update(parameters)
        self.names["t"] = self.t
        self.velocity_set = set(q_dot)
        self.coordinate_set = set(q)
        definitions = self._definitions()
        n = len(coordinates)

        mass, mass_kind = self._mass(n, q, parameter_values, parameters)
        forces = self._forces(coordinates)
        potential = self._potential()
        holonomic, nonholonomic = self._constraints()
        invariants = self._invariants()
        if potential is not None and ENERGY in self.declared:
            self.warnings.append(f"{self.source}: the name '{ENERGY}' is declared as a "
                                 f"{self.declared[ENERGY]}; the energy invariant is not added")
        elif potential is not None and mass is not None:
            qd = sp.Matrix(q_dot)
            invariants[ENERGY] = sp.expand((qd.T * mass * qd)[0, 0] / 2) + potential
        initial = self._initial(coordinates, parameter_values)
        simulate = self._simulate()
        output = self._output(simulate)
        equilibria = self._equilibria(coordinates)
        reference = self._reference(coordinates, parameter_values)
        workprecision = self._workprecision()
        sweep = self._sweep(coordinates, parameters)
        self._apply_leftover_overrides()

        if self.problems:
            self.problems.sort(key=lambda p: (p.line is None, p.line or 0))
            raise SpecError(self.source, self.problems)
        return Spec(
            source=self.source, text=self.text, name=name, description=description,
            coordinates=tuple(coordinates), q=q, q_dot=q_dot, t=self.t,
            parameters=parameters, parameter_values=parameter_values, definitions=definitions,
            mass=mass, mass_kind=mass_kind, forces=forces, potential=potential,
            holonomic=tuple(holonomic), nonholonomic=tuple(nonholonomic),
            invariants=invariants, initial=initial, simulate=simulate, output=output,
            equilibria=equilibria, lines=dict(self.lines), warnings=tuple(self.warnings),
            reference=reference, workprecision=workprecision, sweep=sweep,
        )

    def _version(self) -> None:
        node = self.section("cdyn")
        if node is None:
            return
        value = self.number(node, "cdyn", integer=True)
        if value is not None and value != SPEC_VERSION:
            self.fail("cdyn", f"unsupported spec format version {value} (this cdyn reads "
                      f"version {SPEC_VERSION})", node)

    def _name(self) -> str:
        node = self.section("name")
        if node is None:
            return self.default_name
        value = self.string(node, "name")
        if value is None:
            return self.default_name
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", value) or len(value) > 100:
            self.fail("name", "must be a file-name-safe word (letters, digits, _ . -)", node)
        return value

    def _coordinates(self) -> list[str]:
        node = self.section("coordinates")
        if node is None:
            self.fail("coordinates", "is required: list the generalized coordinates, "
                      "e.g. coordinates: [x1, x2]")
            return []
        names = []
        for i, (name, child) in enumerate(self.name_list(node, "coordinates")):
            if self.declare(name, "coordinate", f"coordinates[{i}]", child):
                names.append(name)
        if node.kind == "seq" and not node.items:
            self.fail("coordinates", "must list at least one coordinate", node)
        return names

    def _parameters(self) -> tuple[dict[str, sp.Symbol], dict[str, sp.Expr]]:
        symbols: dict[str, sp.Symbol] = {}
        values: dict[str, sp.Expr] = {}
        node = self.section("parameters")
        entries: list[tuple[str, Node | None]] = []
        if node is not None and self.expect_map(node, "parameters", None):
            entries = list(node.items.items())
        # Parameters are numbers or expressions of earlier parameters (and pi).
        known: dict[str, sp.Basic] = {}
        for name, child in entries:
            path = f"parameters.{name}"
            if not self.declare(name, "parameter", path, child):
                continue
            symbol = sp.Symbol(name, real=True)
            if name in self.overrides:
                value = self._override_value(name, known)
            else:
                value = self._constant_expression(child, path, known)
            if value is not None:
                symbols[name] = symbol
                values[name] = value
                known[name] = value
            else:
                # Still declared (issue #9): a bad value is reported once, not again as an
                # "undeclared name" in every expression that uses the parameter.
                symbols[name] = symbol
                known[name] = sp.Integer(1)
        return symbols, values

    def _override_value(self, name: str, known: dict[str, sp.Basic]) -> sp.Expr | None:
        text = self.overrides.pop(name)
        try:
            value = parse_expression(text, known)
        except ExpressionError as exc:
            self.problems.append(Problem(f"--set {name}", str(exc)))
            return None
        if value.free_symbols:
            self.problems.append(Problem(f"--set {name}", "must be a number or an expression "
                                         "of earlier parameters"))
            return None
        return value

    def _apply_leftover_overrides(self) -> None:
        for name in self.overrides:
            known = [k for k, v in self.declared.items() if v == "parameter"]
            hint = difflib.get_close_matches(name, known, n=1)
            extra = f" (did you mean '{hint[0]}'?)" if hint else (
                f"; parameters are: {', '.join(known)}" if known else "; the spec has none")
            self.problems.append(Problem(f"--set {name}", f"no parameter named '{name}'{extra}"))

    def _constant_expression(self, node: Node, path: str, known: dict[str, sp.Basic]
                             ) -> sp.Expr | None:
        value = self.expression(node, path, known)
        if value is None:
            return None
        if value.free_symbols:
            names = ", ".join(sorted(str(s) for s in value.free_symbols))
            self.fail(path, f"must be constant (uses {names})", node)
            return None
        return value

    def _definitions(self) -> dict[str, sp.Expr]:
        node = self.section("definitions")
        out: dict[str, sp.Expr] = {}
        if node is None or not self.expect_map(node, "definitions", None):
            return out
        for name, child in node.items.items():
            path = f"definitions.{name}"
            if not self.declare(name, "definition", path, child):
                continue
            value = self.expression(child, path, self.names)
            if value is not None:
                out[name] = value
                self.names[name] = value  # later expressions see the expression itself
        return out

    def _no_velocities(self, expr: sp.Expr, path: str, node: Node, what: str,
                       hint: str = "") -> bool:
        used = expr.free_symbols & self.velocity_set
        if used:
            names = ", ".join(sorted(str(s) for s in used))
            self.fail(path, f"{what} may not contain velocities ({names}){hint}", node)
            return False
        return True

    def _mass(self, n, q, parameter_values, parameters) -> tuple[sp.Matrix | None, str]:
        node = self.section("mass")
        if node is None:
            return sp.eye(n), "identity"
        if node.kind == "scalar" and node.text.strip() == "identity":
            return sp.eye(n), "identity"
        if node.kind != "seq":
            self.fail("mass", "must be 'identity', a list of n diagonal entries, or an n-by-n "
                      "list of lists", node)
            return None, "invalid"
        rows = node.items
        if rows and all(r.kind == "seq" for r in rows):
            kind = "full"
            if len(rows) != n or any(len(r.items) != n for r in rows):
                shape = f"{len(rows)} rows of lengths {[len(r.items) for r in rows]}"
                self.fail("mass", f"full mass matrix must be {n}x{n} (got {shape})", node)
                return None, "invalid"
            entries = [[(f"mass[{i}][{j}]", c) for j, c in enumerate(r.items)]
                       for i, r in enumerate(rows)]
        elif all(r.kind == "scalar" for r in rows):
            kind = "diagonal"
            if len(rows) != n:
                self.fail("mass", f"diagonal mass needs {n} entries (one per coordinate), got "
                          f"{len(rows)}", node)
                return None, "invalid"
            entries = None
        else:
            self.fail("mass", "mix of numbers and rows: give a list of n entries or n rows",
                      node)
            return None, "invalid"
        M = sp.zeros(n, n)
        ok = True
        if entries is None:
            for i, child in enumerate(rows):
                value = self.expression(child, f"mass[{i}]", self.names)
                if value is None or not self._no_velocities(value, f"mass[{i}]", child,
                                                             "the mass matrix"):
                    ok = False
                    continue
                M[i, i] = value
        else:
            for i, row in enumerate(entries):
                for j, (path, child) in enumerate(row):
                    value = self.expression(child, path, self.names)
                    if value is None or not self._no_velocities(value, path, child,
                                                                 "the mass matrix"):
                        ok = False
                        continue
                    M[i, j] = value
            if ok:
                for i in range(n):
                    for j in range(i + 1, n):
                        if sp.simplify(M[i, j] - M[j, i]) != 0:
                            self.fail("mass", f"mass matrix is not symmetric: entry [{i}][{j}] "
                                      f"= {M[i, j]} but [{j}][{i}] = {M[j, i]}", node)
                            ok = False
        if not ok:
            return None, "invalid"
        # A constant mass matrix can be checked for positive definiteness right now.
        subs = {parameters[k]: v for k, v in parameter_values.items()}
        numeric = M.subs(subs)
        if not numeric.free_symbols:
            import numpy as np

            try:
                values = np.array(numeric.evalf(), dtype=float)
            except (OverflowError, TypeError, ValueError):
                values = np.full((n, n), np.nan)
            if not np.isfinite(values).all():  # issue #9: 10**400 was an internal error
                self.fail("mass", "mass matrix entries are not finite numbers at the "
                          "parameter values", node)
                return None, "invalid"
            eigs = np.linalg.eigvalsh((values + values.T) / 2)
            if eigs.size and eigs.min() <= 0:  # size 0: no coordinates (reported there)
                self.fail("mass", f"mass matrix is not positive definite (smallest eigenvalue "
                          f"{eigs.min():.6g})", node)
                return None, "invalid"
        return M, kind

    def _forces(self, coordinates: list[str]) -> sp.Matrix:
        n = len(coordinates)
        Q = sp.zeros(n, 1)
        node = self.section("forces")
        if node is None:
            return Q
        if node.kind == "seq":
            if len(node.items) != n:
                self.fail("forces", f"needs {n} entries (one per coordinate: "
                          f"{', '.join(coordinates)}), got {len(node.items)}", node)
                return Q
            for i, child in enumerate(node.items):
                value = self.expression(child, f"forces[{i}]", self.names)
                if value is not None:
                    Q[i] = value
        elif node.kind == "map":
            for key, child in node.items.items():
                path = f"forces.{key}"
                self.lines[path] = node.key_lines.get(key, child.line)
                if key not in coordinates:
                    self.fail(path, _unknown_key_message(key, coordinates, what="coordinate"),
                              child)
                    continue
                value = self.expression(child, path, self.names)
                if value is not None:
                    Q[coordinates.index(key)] = value
        else:
            self.fail("forces", f"must be a list (one entry per coordinate) or a mapping "
                      f"coordinate: expression, got {node.describe()}", node)
        return Q

    def _potential(self) -> sp.Expr | None:
        node = self.section("potential")
        if node is None:
            return None
        value = self.expression(node, "potential", self.names)
        if value is None or not self._no_velocities(value, "potential", node, "the potential"):
            return None
        return value

    def _constraints(self) -> tuple[list[sp.Expr], list[sp.Expr]]:
        holonomic: list[sp.Expr] = []
        nonholonomic: list[sp.Expr] = []
        node = self.section("constraints")
        if node is None or not self.expect_map(node, "constraints", ("holonomic", "nonholonomic")):
            return holonomic, nonholonomic
        for key, target in (("holonomic", holonomic), ("nonholonomic", nonholonomic)):
            child = node.items.get(key)
            if child is None or child.is_null:
                continue
            path = f"constraints.{key}"
            if child.kind != "seq":
                self.fail(path, f"must be a list of expressions, got {child.describe()}", child)
                continue
            for i, entry in enumerate(child.items):
                entry_path = f"{path}[{i}]"
                self.lines[entry_path] = entry.line
                value = self.expression(entry, entry_path, self.names)
                if value is None:
                    continue
                if value == 0:
                    self.fail(entry_path, "constraint is identically zero", entry)
                    continue
                if key == "holonomic":
                    if self._no_velocities(value, entry_path, entry, "holonomic constraints",
                                           "; list it under constraints.nonholonomic"):
                        target.append(value)
                elif not value.free_symbols & self.velocity_set:
                    self.warnings.append(
                        f"{self.source}:{entry.line}: {entry_path}: contains no velocities; "
                        "treated as holonomic")
                    holonomic.append(value)
                else:
                    target.append(value)
        return holonomic, nonholonomic

    def _invariants(self) -> dict[str, sp.Expr]:
        out: dict[str, sp.Expr] = {}
        node = self.section("invariants")
        if node is None or not self.expect_map(node, "invariants", None):
            return out
        for name, child in node.items.items():
            path = f"invariants.{name}"
            if not self.declare(name, "invariant", path, child):
                continue
            value = self.expression(child, path, self.names)
            if value is not None:
                out[name] = value
        return out

    def _value_map(self, node: Node, path: str, allowed: dict[str, str],
                   known: dict[str, sp.Basic]) -> dict[str, sp.Expr]:
        out: dict[str, sp.Expr] = {}
        if not self.expect_map(node, path, None):
            return out
        for key, child in node.items.items():
            child_path = f"{path}.{key}"
            if key not in allowed:
                self.fail(child_path, _unknown_key_message(key, tuple(allowed), what=next(
                    iter(allowed.values()), "name")), child)
                continue
            value = self._constant_expression(child, child_path, known)
            if value is not None:
                out[key] = value
        return out

    def _initial(self, coordinates: list[str], parameter_values: dict[str, sp.Expr]
                 ) -> InitialData:
        node = self.section("initial")
        if node is None:
            return InitialData()
        allowed = ("q", "q_dot", "guess", "consistency", "tolerance")
        if not self.expect_map(node, "initial", allowed):
            return InitialData()
        # Initial values may use parameters (by value, after --set) and pi.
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
            result[key] = self._value_map(child, f"initial.{key}", names, known)
        consistency = "project"
        if (child := node.items.get("consistency")) is not None:
            value = self.string(child, "initial.consistency")
            if value is not None and value not in ("project", "check"):
                self.fail("initial.consistency", f"must be 'project' or 'check', got '{value}'",
                          child)
            elif value is not None:
                consistency = value
        tolerance = 1e-10
        if (child := node.items.get("tolerance")) is not None:
            value = self.number(child, "initial.tolerance", positive=True)
            if value is not None:
                tolerance = value
        return InitialData(q=result["q"], q_dot=result["q_dot"], guess=result["guess"],
                           consistency=consistency, tolerance=tolerance)

    def _simulate(self) -> SimulateOptions:
        node = self.section("simulate")
        if node is None:
            return SimulateOptions()
        allowed = ("t_start", "t_end", "method", "rtol", "atol", "formulation", "baumgarte",
                   "max_steps", "max_wall_time", "backend")
        if not self.expect_map(node, "simulate", allowed):
            return SimulateOptions()
        values: dict = {}
        items = node.items
        self.numbers(items, "simulate", ("t_start", "t_end"), values)
        self.numbers(items, "simulate", ("rtol", "atol", "max_wall_time"), values, positive=True)
        self.numbers(items, "simulate", ("max_steps",), values, positive=True, integer=True)
        self._at_most(items, "simulate.max_steps", values, "max_steps", MAX_STEPS_LIMIT)
        for key, choices in (("method", METHOD_NAMES), ("formulation", FORMULATION_NAMES),
                             ("backend", BACKEND_NAMES)):
            if key in items:
                v = self.string(items[key], f"simulate.{key}")
                if v is not None and v not in choices:
                    self.fail(f"simulate.{key}", _unknown_key_message(v, choices, what=key),
                              items[key])
                elif v is not None:
                    values[key] = v
        if "baumgarte" in items:
            child = items["baumgarte"]
            if self.expect_map(child, "simulate.baumgarte", ("alpha", "beta")):
                for key in ("alpha", "beta"):
                    if key in child.items:
                        v = self.number(child.items[key], f"simulate.baumgarte.{key}")
                        if v is not None:
                            if v < 0:
                                self.fail(f"simulate.baumgarte.{key}", "must be >= 0",
                                          child.items[key])
                            values[f"baumgarte_{key}"] = v
        options = SimulateOptions(**values)
        if options.t_end <= options.t_start:
            self.fail("simulate.t_end", f"must be greater than t_start ({options.t_start:g}), "
                      f"got {options.t_end:g}", items.get("t_end", node))
        return options

    def _output(self, simulate: SimulateOptions) -> OutputOptions:
        node = self.section("output")
        if node is None:
            return OutputOptions()
        if not self.expect_map(node, "output", ("samples", "every", "times", "include")):
            return OutputOptions()
        items = node.items
        chosen = [k for k in ("samples", "every", "times") if k in items]
        if len(chosen) > 1:
            self.fail("output", f"give only one of samples, every, times (got {', '.join(chosen)})",
                      node)
        samples: int | None = 1001 if not chosen else None
        every = None
        times = None
        if "samples" in items:
            v = self.number(items["samples"], "output.samples", positive=True, integer=True)
            if v is not None and v < 2:
                self.fail("output.samples", "must be at least 2", items["samples"])
            samples = int(v) if v is not None else None
        if samples is not None and samples > MAX_SAMPLES:
            self.fail("output.samples", f"must be at most {MAX_SAMPLES}", items["samples"])
        if "every" in items:
            every = self.number(items["every"], "output.every", positive=True)
            span = simulate.t_end - simulate.t_start
            if every is not None and span > 0 and span / every > MAX_SAMPLES:
                self.fail("output.every", f"gives too many samples ({span / every:.3g}; at most "
                          f"{MAX_SAMPLES})", items["every"])
        if "times" in items:
            child = items["times"]
            if child.kind != "seq" or not child.items:
                self.fail("output.times", "must be a non-empty list of times", child)
            else:
                vals = [self.number(c, f"output.times[{i}]") for i, c in enumerate(child.items)]
                if all(v is not None for v in vals):
                    if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
                        self.fail("output.times", "must be strictly increasing", child)
                    elif vals[0] < simulate.t_start or vals[-1] > simulate.t_end:
                        self.fail("output.times", "must lie within [t_start, t_end]", child)
                    times = tuple(vals)
        include: tuple[str, ...] = ()
        if "include" in items:
            child = items["include"]
            if child.kind != "seq":
                self.fail("output.include", "must be a list", child)
            else:
                names = []
                for i, c in enumerate(child.items):
                    v = self.string(c, f"output.include[{i}]")
                    if v is not None and v not in OUTPUT_EXTRAS:
                        self.fail(f"output.include[{i}]",
                                  _unknown_key_message(v, OUTPUT_EXTRAS, what="dataset"), c)
                    elif v is not None:
                        names.append(v)
                include = tuple(names)
        return OutputOptions(samples=samples, every=every, times=times, include=include)

    def _equilibria(self, coordinates: list[str]) -> dict:
        node = self.section("equilibria")
        if node is None:
            return {}
        allowed = ("bounds", "starts", "seed", "symbolic_timeout")
        if not self.expect_map(node, "equilibria", allowed):
            return {}
        out: dict = {}
        items = node.items
        if "bounds" in items:
            child = items["bounds"]
            bounds = {}
            if self.expect_map(child, "equilibria.bounds", tuple(coordinates)):
                for key, pair in child.items.items():
                    path = f"equilibria.bounds.{key}"
                    if key not in coordinates:
                        continue
                    if pair.kind != "seq" or len(pair.items) != 2:
                        self.fail(path, "must be [low, high]", pair)
                        continue
                    lo = self.number(pair.items[0], path)
                    hi = self.number(pair.items[1], path)
                    if lo is not None and hi is not None:
                        if hi <= lo:
                            self.fail(path, "high must exceed low", pair)
                        elif max(abs(lo), abs(hi)) > MAX_BOUND:
                            self.fail(path, f"is too wide (|low|, |high| at most {MAX_BOUND:g})",
                                      pair)
                        bounds[key] = (lo, hi)
            out["bounds"] = bounds
        self.numbers(items, "equilibria", ("starts",), out, positive=True, integer=True)
        self.numbers(items, "equilibria", ("seed",), out, integer=True)
        self.numbers(items, "equilibria", ("symbolic_timeout",), out, positive=True)
        # issue #9: a negative seed, 10**12 starts or a 1e300 s timeout were internal errors
        # or never finished.
        if out.get("seed", 0) < 0:
            self.fail("equilibria.seed", "must be >= 0", items["seed"])
        self._at_most(items, "equilibria.starts", out, "starts", MAX_STARTS)
        self._at_most(items, "equilibria.symbolic_timeout", out, "symbolic_timeout",
                      MAX_SYMBOLIC_TIMEOUT)
        return out


    def _reference(self, coordinates: list[str], parameter_values: dict) -> dict:
        """`reference`: closed-form q(t) (and optionally q_dot(t)) or values at a time."""
        node = self.section("reference")
        if node is None:
            return {}
        if not self.expect_map(node, "reference", ("q", "q_dot", "values", "t", "source")):
            return {}
        items = node.items
        out: dict = {}
        known = {**parameter_values, "t": self.t}
        if "q" in items and "values" in items:
            self.fail("reference", "give either closed-form `q` or `values`, not both", node)
        for key, names in (("q", coordinates), ("q_dot", [c + VELOCITY_SUFFIX
                                                          for c in coordinates])):
            if key not in items:
                continue
            child = items[key]
            if not self.expect_map(child, f"reference.{key}", tuple(names)):
                continue
            exprs = {}
            for name, value in child.items.items():
                if name not in names:
                    continue
                expr = self.expression(value, f"reference.{key}.{name}", known)
                if expr is not None:
                    if expr.free_symbols - {self.t}:
                        self.fail(f"reference.{key}.{name}", "may use only t, parameters and "
                                  "constants", value)
                    else:
                        exprs[name] = expr
            if set(exprs) != set(names) and not self.problems:
                missing = ", ".join(sorted(set(names) - set(exprs)))
                self.fail(f"reference.{key}", f"needs every coordinate (missing {missing})",
                          child)
            out[key] = exprs
        if "values" in items:
            child = items["values"]
            if self.expect_map(child, "reference.values", tuple(coordinates)):
                vals = {}
                for name, value in child.items.items():
                    v = self.number(value, f"reference.values.{name}")
                    if v is not None and name in coordinates:
                        vals[name] = v
                out["values"] = vals
        if "t" in items:
            v = self.number(items["t"], "reference.t")
            if v is not None:
                out["t"] = v
        if "source" in items:
            out["source"] = self.string(items["source"], "reference.source") or ""
        return out

    def _workprecision(self) -> dict:
        """`workprecision`: the default study of `cdyn workprecision` for this spec."""
        node = self.section("workprecision")
        if node is None:
            return {}
        allowed = ("methods", "formulations", "tolerances", "t_end", "repeat", "components",
                   "atol_ratio")
        if not self.expect_map(node, "workprecision", allowed):
            return {}
        items = node.items
        out: dict = {}
        for key, choices in (("methods", METHOD_NAMES[:-1]), ("formulations",
                                                                FORMULATION_NAMES)):
            if key in items:
                child = items[key]
                if child.kind != "seq":
                    self.fail(f"workprecision.{key}", "must be a list", child)
                    continue
                values = []
                for i, c in enumerate(child.items):
                    v = self.string(c, f"workprecision.{key}[{i}]")
                    if v is not None and v not in choices:
                        self.fail(f"workprecision.{key}[{i}]", _unknown_key_message(
                            v, choices, what=key[:-1]), c)
                    elif v is not None:
                        values.append(v)
                out[key] = values
        if "tolerances" in items:
            child = items["tolerances"]
            if child.kind == "scalar" and not child.is_null:
                problem = tolerance_list_problem(child.text)
                if problem:
                    self.fail("workprecision.tolerances", problem, child)
                else:
                    out["tolerances"] = child.text
            elif child.kind == "seq" and child.items:
                vals = [self.number(c, f"workprecision.tolerances[{i}]", positive=True)
                        for i, c in enumerate(child.items)]
                if all(v is not None for v in vals):
                    out["tolerances"] = [c.text for c in child.items]
            else:  # issue #9: a mapping here was an internal error
                self.fail("workprecision.tolerances", "must be START:STOP:COUNT, a comma list "
                          "or a list of positive numbers", child)
        self.numbers(items, "workprecision", ("t_end", "atol_ratio"), out, positive=True)
        self.numbers(items, "workprecision", ("repeat",), out, positive=True, integer=True)
        self._at_most(items, "workprecision.repeat", out, "repeat", MAX_REPEAT)
        if "components" in items:
            v = self.string(items["components"], "workprecision.components")
            if v not in ("q", "q_dot", "all"):
                self.fail("workprecision.components", "must be q, q_dot or all",
                          items["components"])
            else:
                out["components"] = v
        return out

    def _sweep(self, coordinates: list[str], parameters: dict) -> dict:
        """`sweep`: the default sweep of `cdyn sweep` for this spec (cdyn.engine.batch).

        Returns ``{"grid": [Variable], "random": [Variable], "initial": [Variable],
        "samples": int, "seed": int, "task": str}`` with only the keys given."""
        node = self.section("sweep")
        if node is None:
            return {}
        allowed = ("grid", "random", "initial", "samples", "seed", "task")
        if not self.expect_map(node, "sweep", allowed):
            return {}
        from cdyn.engine.spec.sweep_syntax import TASK_KINDS, variable

        items = node.items
        out: dict = {}
        for key in ("grid", "random", "initial"):
            if key not in items:
                continue
            child = items[key]
            if not self.expect_map(child, f"sweep.{key}", None):
                continue
            found = []
            for name, value in child.items.items():
                path = f"sweep.{key}.{name}"
                if key != "initial" and name not in parameters:
                    hint = difflib.get_close_matches(name, list(parameters), n=1)
                    self.fail(path, f"no parameter named '{name}'" + (
                        f"; did you mean '{hint[0]}'?" if hint else
                        f"; parameters are: {', '.join(parameters) or 'none'}"), value)
                    continue
                if value.kind == "seq":
                    text = ",".join(c.text for c in value.items if c.kind == "scalar")
                    if len(value.items) < 1 or any(c.kind != "scalar" for c in value.items):
                        self.fail(path, "must be a list of numbers", value)
                        continue
                elif value.kind == "scalar" and not value.is_null:
                    text = value.text
                else:
                    self.fail(path, f"must be text such as '0:1:5' or 'uniform(0, 1)', got "
                              f"{value.describe()}", value)
                    continue
                try:
                    var = variable(name, text, random={"grid": False, "random": True}.get(key),
                                   initial=key == "initial")
                except ValueError as exc:
                    self.fail(path, str(exc), value)
                    continue
                if key == "initial":
                    coord = name.split(".", 1)[1]
                    if name.startswith("q_dot.") and coord.endswith(VELOCITY_SUFFIX):
                        coord = coord[: -len(VELOCITY_SUFFIX)]
                    if coord not in coordinates:
                        self.fail(path, f"no coordinate '{coord}' (coordinates: "
                                  f"{', '.join(coordinates)})", value)
                        continue
                found.append(var)
            out[key] = found
        self.numbers(items, "sweep", ("samples",), out, positive=True, integer=True)
        self.numbers(items, "sweep", ("seed",), out, integer=True)
        if out.get("seed", 0) < 0:
            self.fail("sweep.seed", "must be >= 0", items["seed"])
        if "task" in items:
            v = self.string(items["task"], "sweep.task")
            if v is not None and v not in TASK_KINDS:
                self.fail("sweep.task", _unknown_key_message(v, TASK_KINDS, what="task"),
                          items["task"])
            elif v is not None:
                out["task"] = v
        draws = [v.name for k in ("random", "initial") for v in out.get(k, ())
                 if v.distribution is not None]
        if draws and "samples" not in out:
            self.fail("sweep.samples", f"is required with random variables "
                      f"({', '.join(draws)})", node)
        if "samples" in out and not draws:
            self.fail("sweep.samples", "there is no random variable to draw",
                      items["samples"])
        return out


def tolerance_list_problem(text: str) -> str | None:
    """What is wrong with a work-precision tolerance list (``1e-4:1e-12:9`` or
    ``1e-6,1e-8``), or None. Checked before any array is made (issue #9: a COUNT of 10**9
    allocated 8 GB)."""
    text = str(text).strip()
    parts = text.split(":") if ":" in text else [p for p in text.split(",") if p.strip()]
    try:
        if ":" in text:
            if len(parts) != 3:
                raise ValueError
            values = [float(parts[0]), float(parts[1])]
            count = int(parts[2])
        else:
            values = [float(p) for p in parts]
            count = len(values)
    except ValueError:
        return f"cannot read '{_clip(text)}' (use 1e-4:1e-12:9 or 1e-6,1e-8)"
    if not values or any(not (v > 0 and math.isfinite(v)) for v in values) or count < 1:
        return f"must be positive numbers, got '{_clip(text)}'"
    if count > MAX_TOLERANCES:
        return f"at most {MAX_TOLERANCES} tolerances, got {count}"
    return None


def _name_problem(name: str) -> str | None:
    if not _NAME_RE.match(name):
        return (f"'{_clip(name)}' is not a valid name (letters, digits and _, starting with "
                "a letter)")
    if keyword.iskeyword(name) or keyword.issoftkeyword(name):
        return f"'{name}' is a Python keyword and cannot be a name"
    if name in _RESERVED:
        return f"'{name}' is reserved (t, pi and function names cannot be declared)"
    if name.endswith(VELOCITY_SUFFIX):
        return f"'{name}' ends in '{VELOCITY_SUFFIX}', which is reserved for velocities"
    if len(name) > 64:
        return "name is too long (at most 64 characters)"
    return None


def _unknown_key_message(key: str, allowed, what: str = "key") -> str:
    hint = difflib.get_close_matches(str(key), list(allowed), n=1, cutoff=0.6)
    extra = f"; did you mean '{hint[0]}'?" if hint else f"; expected one of: {', '.join(allowed)}"
    return f"unknown {what} '{_clip(str(key))}'{extra}"


def _clip(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[:limit] + "..."
