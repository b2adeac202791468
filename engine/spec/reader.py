"""Reading the nodes of a composed YAML tree, collecting problems instead of stopping.

:class:`SpecReader` is what every section reader of the spec language is given: it reads
numbers, strings, expressions and name lists from :class:`~cdyn.engine.spec.yaml_source.Node`
objects, records the YAML line of each field, and collects each problem (field, message,
line) so that one :class:`~cdyn.engine.errors.SpecError` reports them all at the end.
"""

from __future__ import annotations

import difflib
import keyword
import math
import re
from collections.abc import Iterator, Mapping

import sympy as sp

from cdyn.engine.errors import ExpressionError, Problem, SpecError
from cdyn.engine.spec.expressions import CONSTANTS, FUNCTIONS, parse_expression
from cdyn.engine.spec.yaml_source import Node

#: Suffix of a coordinate's velocity name (``x1`` -> ``x1_dot``); names may not end in it.
VELOCITY_SUFFIX = "_dot"
#: Longest declared name: longer names are typos or generated garbage.
MAX_NAME_LENGTH = 64
#: Longest number text read exactly; a longer one cannot fit a double anyway, and reading
#: a many-thousand-digit integer hits Python's int-from-text limit.
MAX_NUMBER_TEXT = 400

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
#: The index values in the name of an expanded entry: ``[i=7]``, ``[i=2, j=3]``.
_BINDING_RE = re.compile(r"\[[A-Za-z][A-Za-z0-9_]*=-?\d+(, [A-Za-z][A-Za-z0-9_]*=-?\d+)*\]")
_NUMBER_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_RESERVED = {"t", *CONSTANTS, *FUNCTIONS}
#: YAML 1.1 float spellings of not-a-number and infinity (signs stripped, lower case).
_NON_FINITE = (".nan", ".inf")
#: How infinities and NaN are written as words (``inf``, ``Infinity``, ``nan``): read as
#: names by the expression parser, so "undeclared name 'inf'" says that values are finite.
NON_FINITE_WORDS = ("inf", "infinity", "nan")


class SpecReader:
    """The reading state of one spec: its root node, the problems, warnings and lines.

    Parameters
    ----------
    root : Node
        The composed YAML tree.
    source : str
        File name (or ``<spec>``) that messages are located in.

    Attributes
    ----------
    problems : list of Problem
        Every problem found so far; :meth:`raise_problems` reports them together.
    warnings : list of str
        Complete warning lines (``FILE:LINE: field: message``).
    lines : dict of str to int
        YAML line of each field read, for messages raised after validation.
    declared : dict of str to str
        Every declared name and what declared it ("coordinate", "parameter", ...).
    used : set of str
        Every declared name an expression read so far refers to (:meth:`warn_unused`).
    labels : dict of str to str
        The name problems use for a field made by expanding an indexed family
        (``constraints.holonomic[6]`` -> ``constraints.holonomic[i=7]``; see
        :mod:`.families`), with the fields below it.
    index_parameters : set of str
        The parameters whose values the family expansion wrote into the entries (range
        ends and subscripts, the ``N`` of ``1..N``): they decide the model's structure.
    """

    def __init__(self, root: Node, source: str):
        self.root = root
        self.source = source
        self.problems: list[Problem] = []
        self.warnings: list[str] = []
        self.lines: dict[str, int] = {}
        self.declared: dict[str, str] = {}
        self.used: set[str] = set()
        #: Problems that cause others (:meth:`fail_first`).
        self.causes: list[Problem] = []
        self.labels: dict[str, str] = {}
        self.index_parameters: set[str] = set()
        #: The did-you-mean found for each undeclared name: one search per name (a
        #: search among the 20,000 names of a large family takes a tenth of a second,
        #: and one mistake in a template repeats in every expanded entry).
        self._hints: dict[str, str] = {}

    # --- problems ---------------------------------------------------------------------
    def fail(self, field_name: str, message: str, node: Node | None = None) -> None:
        """Record a problem at ``node``'s line (or the field's recorded line, if any)."""
        line = node.line if node is not None else self.lines.get(field_name)
        self.problems.append(Problem(self.label(field_name), message, line))

    def label(self, field_name: str) -> str:
        """``field_name`` under its expanded entry's name (:attr:`labels`), if it has one."""
        if not self.labels:
            return field_name
        for cut in [len(field_name)] + [m.start() for m in
                                        re.finditer(r"[.\[]", field_name)][::-1]:
            head = self.labels.get(field_name[:cut])
            if head is not None:
                return head + field_name[cut:]
        return field_name

    def fail_first(self, field_name: str, message: str, node: Node | None = None) -> None:
        """:meth:`fail` for a problem that causes others (no coordinates: every section
        sized by them fails too): it is reported before them, whatever its line."""
        self.fail(field_name, message, node)
        self.causes.append(self.problems[-1])

    def raise_problems(self) -> None:
        """Raise one SpecError listing every problem in line order, the causes of others
        (:meth:`fail_first`) before them (none: return)."""
        if self.problems:
            self.problems.sort(key=lambda p: (all(p is not c for c in self.causes),
                                              p.line is None, p.line or 0))
            raise SpecError(self.source, _first_per_template(self.problems)
                            if self.labels else self.problems)

    # --- structure --------------------------------------------------------------------
    def section(self, key: str) -> Node | None:
        """The top-level section ``key``, or None when absent or null (its line recorded)."""
        node = self.root.items.get(key)
        if node is not None:
            self.lines[key] = self.root.key_lines.get(key, node.line)
        if node is None or node.is_null:
            return None
        return node

    def expect_map(self, node: Node, field_name: str, allowed: tuple[str, ...] | None) -> bool:
        """Whether ``node`` is a mapping; records its keys' lines and refuses unknown keys
        (any key is allowed when ``allowed`` is None)."""
        if node.kind != "map":
            self.fail(field_name, f"must be a mapping, got {node.describe()}", node)
            return False
        for key, child in node.items.items():
            path = f"{field_name}.{key}"
            self.lines[path] = node.key_lines.get(key, child.line)
            if allowed is not None and key not in allowed:
                self.fail(path, unknown_key_message(key, allowed), child)
        return True

    # --- scalars ----------------------------------------------------------------------
    def number(self, node: Node, field_name: str, *, positive: bool = False,
               integer: bool = False) -> float | None:
        """A finite number (an int when ``integer``), or None after recording why not."""
        if node.kind != "scalar" or node.tag in ("null", "bool"):
            self.fail(field_name, f"must be a number, got {node.describe()}", node)
            return None
        text = node.text.strip()
        if node.tag == "float" and text.lower().lstrip("+-") in _NON_FINITE:
            # .nan and .inf would pass every comparison-based bound below.
            self.fail(field_name, f"must be finite, got '{text}'", node)
            return None
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            self.fail(field_name, f"must be {kind}, got '{clip(text)}'", node)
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

    def at_most(self, items: dict, field_name: str, out: dict, key: str, limit) -> None:
        """Refuse ``out[key]`` above ``limit`` (and drop it), at the line of ``items[key]``."""
        if key in out and out[key] > limit:
            self.fail(field_name, f"must be at most {limit:g}", items[key])
            del out[key]

    def string(self, node: Node, field_name: str) -> str | None:
        """The text of a scalar, or None after recording why not."""
        if node.kind != "scalar" or node.tag in ("null",):
            self.fail(field_name, f"must be a string, got {node.describe()}", node)
            return None
        return node.text

    def expression(self, node: Node, field_name: str, names: dict[str, sp.Basic]
                   ) -> sp.Expr | None:
        """A sympy expression over ``names`` (numbers read exactly), or None after recording
        why not."""
        if node.kind == "scalar" and _NUMBER_RE.match(node.text.strip()):
            return self._exact_number(node, field_name)
        if node.kind == "scalar" and node.tag == "float" and not node.quoted and \
                node.text.strip().lower().lstrip("+-") in _NON_FINITE:
            self.fail(field_name, f"must be finite, got '{node.text}'", node)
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
            return parse_expression(node.text, _Uses(names, self.used))
        except ExpressionError as exc:
            message = str(exc)
            if message not in self._hints:
                self._hints[message] = with_suggestion(message, names)
            self.fail(field_name, self._hints[message], node)
            return None

    def _exact_number(self, node: Node, field_name: str) -> sp.Expr | None:
        """A number read from its text, exactly (YAML 1.1 would make 010 octal and 1e-10 a
        string). It must fit a double: 1e999999999 would make sympy build 10**999999999."""
        text = node.text.strip()
        if len(text) > MAX_NUMBER_TEXT or not math.isfinite(float(text)) or (
                float(text) == 0 and re.search(r"[1-9]", text.split("e")[0].split("E")[0])):
            self.fail(field_name, "number is too large or too small (beyond the range of "
                      "a double)", node)
            return None
        return sp.Integer(int(text)) if re.fullmatch(r"[+-]?\d+", text) else sp.Rational(text)

    def no_velocities(self, expr: sp.Expr, velocities: set[sp.Symbol], path: str,
                      node: Node, what: str, hint: str = "") -> bool:
        """Whether ``expr`` is free of ``velocities``; records a problem naming them if not."""
        used = expr.free_symbols & velocities
        if used:
            names = ", ".join(sorted(str(s) for s in used))
            self.fail(path, f"{what} may not contain velocities ({names}){hint}", node)
            return False
        return True

    def warn_unused(self) -> None:
        """A warning for each declared parameter and definition that no expression uses
        (not the model, not another parameter or definition, not the initial data)."""
        for name, what in self.declared.items():
            section = {"parameter": "parameters", "definition": "definitions"}.get(what)
            if section is None or name in self.used:
                continue
            path = f"{section}.{name}"
            where = f"{self.source}:{self.lines[path]}" if path in self.lines else self.source
            self.warnings.append(
                f"{where}: {path}: the {what} '{name}' is declared but no expression uses it "
                "(a misspelt use, or left over: remove it, or use it where it was meant)")

    # --- names ------------------------------------------------------------------------
    def name_list(self, node: Node, field_name: str) -> list[tuple[str, Node]]:
        """The (name, node) entries of a YAML list of names; bad entries are recorded."""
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
        """Declare ``name`` as a ``what``; False (recorded) if invalid or already declared."""
        problem = name_problem(name)
        if problem:
            self.fail(field_name, problem, node)
            return False
        if name in self.declared:
            self.fail(field_name, f"'{name}' is already declared as a {self.declared[name]}", node)
            return False
        self.declared[name] = what
        return True


class _Uses(Mapping):
    """The names an expression may use, recording each one it looks up into ``used``."""

    def __init__(self, names: Mapping[str, sp.Basic], used: set[str]):
        self._names, self._used = names, used

    def __getitem__(self, key: str) -> sp.Basic:
        value = self._names[key]
        self._used.add(key)
        return value

    def __contains__(self, key: object) -> bool:
        return key in self._names

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


#: Shortest similarity (difflib's ratio) of a declared name offered as a did-you-mean.
SUGGESTION_CUTOFF = 0.6


def with_suggestion(message: str, names: Mapping[str, sp.Basic]) -> str:
    """An "undeclared name 'yy'" message with the closest declared name, if one is close."""
    found = re.fullmatch(r"undeclared name '([^']*)'", message)
    if not found:
        return message
    if found.group(1).lower() in NON_FINITE_WORDS:
        return f"{message}: values must be finite (there is no inf or nan)"
    hint = difflib.get_close_matches(found.group(1), [*names, *CONSTANTS], n=1,
                                     cutoff=SUGGESTION_CUTOFF)
    return f"{message}; did you mean '{hint[0]}'?" if hint else message


def _first_per_template(problems: list[Problem]) -> list[Problem]:
    """One problem per expanded template (same line, same field but for the index values
    ``[i=7]``), saying how many entries share it: N = 200 copies of one mistake are one."""
    groups: dict[tuple, list[Problem]] = {}
    for p in problems:
        groups.setdefault((p.line, _BINDING_RE.sub("[]", p.field)), []).append(p)
    out = []
    for group in groups.values():
        first = group[0]
        if len(group) > 1 and _BINDING_RE.search(first.field):
            first = Problem(first.field, f"{first.message} (and {len(group) - 1} more "
                            "entries of this template)", first.line)
            out.append(first)
        else:
            out.extend(group)
    return out


def name_problem(name: str) -> str | None:
    """What is wrong with ``name`` as a declared name, or None."""
    if not _NAME_RE.match(name):
        return (f"'{clip(name)}' is not a valid name (letters, digits and _, starting with "
                "a letter)")
    if keyword.iskeyword(name) or keyword.issoftkeyword(name):
        return f"'{name}' is a Python keyword and cannot be a name"
    if name in _RESERVED:
        return f"'{name}' is reserved (t, pi and function names cannot be declared)"
    if name.endswith(VELOCITY_SUFFIX):
        return f"'{name}' ends in '{VELOCITY_SUFFIX}', which is reserved for velocities"
    if len(name) > MAX_NAME_LENGTH:
        return f"name is too long (at most {MAX_NAME_LENGTH} characters)"
    return None


#: Keys that belong inside a section, and where: a top-level `holonomic:` is meant as
#: `constraints.holonomic`.
NESTED_HOMES = {
    "holonomic": "constraints", "nonholonomic": "constraints",
    "q": "initial", "q_dot": "initial", "guess": "initial", "consistency": "initial",
    "tolerance": "initial",
    "t_start": "simulate", "t_end": "simulate", "method": "simulate", "rtol": "simulate",
    "atol": "simulate", "formulation": "simulate", "backend": "simulate",
    "max_steps": "simulate", "max_wall_time": "simulate", "baumgarte": "simulate",
    "samples": "output", "every": "output", "times": "output", "include": "output",
    "bounds": "equilibria", "grid": "sweep", "random": "sweep",
}


def misplaced_key_message(key: str) -> str | None:
    """The message for a top-level key that belongs inside a section, or None."""
    home = NESTED_HOMES.get(str(key))
    if home is None:
        return None
    return (f"unknown key '{key}' at the top level; did you mean '{home}.{key}'? (write it "
            f"under `{home}:`, indented)")


def unknown_key_message(key: str, allowed, what: str = "key") -> str:
    """``unknown KEY 'x'`` with the closest allowed spelling, or the allowed list."""
    hint = difflib.get_close_matches(str(key), list(allowed), n=1, cutoff=0.6)
    extra = f"; did you mean '{hint[0]}'?" if hint else f"; expected one of: {', '.join(allowed)}"
    return f"unknown {what} '{clip(str(key))}'{extra}"


def clip(text: str, limit: int = 40) -> str:
    """``text`` cut to ``limit`` characters (and ``...``), for quoting user input."""
    return text if len(text) <= limit else text[:limit] + "..."
