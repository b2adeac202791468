"""`constraints.unilateral`: gaps g(q, t) >= 0 that a run may touch, leave and hit.

::

    constraints:
      unilateral:
        - y                                               # shorthand: the gap alone
        - {gap: "L**2 - x**2 - y**2", restitution: 0, name: string}
        - {gap: "x - 5", restitution: e, name: wall}

``gap`` is an expression of q, t and the parameters (no velocities); a family entry
(``"y[i]"``) stands for one row per index value, expanded like the other constraint lists
(its rows are named ``constraints.unilateral[i=3]``). ``restitution`` is a number or an
expression of parameters whose value lies in [0, 1] (default 0). ``name`` defaults to the
row's field, ``constraints.unilateral[K]``. Refused (field and line): an unknown key (with
did-you-mean), a gap with velocities or with no coordinate, a restitution outside [0, 1]
or depending on q, q_dot or t, a repeated name. What a run does with the rows is
:mod:`cdyn.engine.integrate.contact`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import sympy as sp

from cdyn.engine.spec.reader import SpecReader, clip
from cdyn.engine.spec.yaml_source import Node

#: The keys of one unilateral row written as a mapping.
UNILATERAL_KEYS = ("gap", "restitution", "name")
#: A row's name: a word (it names the row in events, results and messages).
_ROW_NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_.-]*")
#: Longest row name.
MAX_ROW_NAME_LENGTH = 64


@dataclass(frozen=True)
class UnilateralSpec:
    """One row of `constraints.unilateral`, validated.

    Attributes
    ----------
    name : str
        As given, else the row's field (``constraints.unilateral[K]``, a family row's
        ``constraints.unilateral[i=3]``).
    gap : sympy.Expr
        g(q, t, parameters); the row is satisfied while g >= 0.
    text : str
        ``gap`` as written (for messages).
    restitution : sympy.Expr
        e, a number or an expression of parameters with a value in [0, 1].
    line : int or None
        The row's YAML line.
    field : str
        The row's field, ``constraints.unilateral[K]`` (``[i=3]`` for a family row).
    """

    name: str
    gap: object
    text: str
    restitution: object
    line: int | None = None
    field: str = ""


def read_unilateral(reader: SpecReader, node: Node | None, names: dict[str, sp.Basic],
                    q: tuple[sp.Symbol, ...], q_dot: tuple[sp.Symbol, ...],
                    substitution: dict) -> tuple[UnilateralSpec, ...]:
    """`constraints.unilateral`: a list of gaps or {gap, restitution, name} (see the module).

    Parameters
    ----------
    node : Node or None
        The list (already expanded over its families), None when absent.
    names : dict of str to sympy.Basic
        Every name an expression may use.
    q, q_dot : tuple of sympy.Symbol, length n
    substitution : dict
        Parameter symbol -> value (the restitution's value is checked with it).

    Returns
    -------
    tuple of UnilateralSpec
        The rows that could be read (problems are recorded in ``reader``).
    """
    if node is None or node.is_null:
        return ()
    path0 = "constraints.unilateral"
    if node.kind != "seq":
        reader.fail(path0, "must be a list of gaps (an expression, or {gap, restitution, "
                    f"name}}), got {node.describe()}", node)
        return ()
    rows: list[UnilateralSpec] = []
    first_of: dict[str, str] = {}
    coordinates, velocities = set(q), set(q_dot)
    for k, entry in enumerate(node.items):
        path = f"{path0}[{k}]"
        reader.lines[path] = entry.line
        label = reader.label(path)
        name, restitution, gap_node = label, sp.Integer(0), entry
        if entry.kind == "map":
            if not reader.expect_map(entry, path, UNILATERAL_KEYS):
                continue
            items = entry.items
            if "gap" not in items:
                reader.fail(path, "missing key 'gap' (the expression g(q, t) >= 0)", entry)
                continue
            gap_node = items["gap"]
            if "name" in items:
                name = _read_name(reader, items["name"], f"{path}.name")
            if "restitution" in items:
                restitution = _read_restitution(reader, items["restitution"],
                                                f"{path}.restitution", names,
                                                coordinates | velocities, substitution)
        where = f"{path}.gap" if gap_node is not entry else path
        gap = reader.expression(gap_node, where, names)
        if gap is None:
            continue
        if not reader.no_velocities(gap, velocities, where, gap_node, "a unilateral gap",
                                    " (a gap is a function of q and t)"):
            continue
        if not gap.free_symbols & coordinates:
            reader.fail(where, f"'{clip(gap_node.text)}' depends on no coordinate (a gap "
                        "is a function of q that the motion can close)", gap_node)
            continue
        if name is not None and name in first_of:
            reader.fail(f"{path}.name", f"duplicate unilateral row name '{name}' (also "
                        f"{first_of[name]})", entry)
            continue
        if name is not None:
            first_of[name] = path
        if name is not None and restitution is not None:
            rows.append(UnilateralSpec(name, gap, gap_node.text, restitution, entry.line,
                                      label))
    return tuple(rows)


def _read_name(reader: SpecReader, node: Node, path: str) -> str | None:
    """``constraints.unilateral[K].name``: a word of at most MAX_ROW_NAME_LENGTH
    characters."""
    value = reader.string(node, path)
    if value is None:
        return None
    if not _ROW_NAME_RE.fullmatch(value) or len(value) > MAX_ROW_NAME_LENGTH:
        reader.fail(path, f"'{clip(value)}' is not a row name (a word of letters, digits, "
                    f"_ . -, starting with a letter, at most {MAX_ROW_NAME_LENGTH} "
                    "characters)", node)
        return None
    return value


def _read_restitution(reader: SpecReader, node: Node, path: str,
                      names: dict[str, sp.Basic], state: set, substitution: dict):
    """``restitution``: a constant expression (numbers, parameters) whose value lies in
    [0, 1]; None after recording why not."""
    value = reader.expression(node, path, names)
    if value is None:
        return None
    if value.free_symbols & state or any(str(s) == "t" for s in value.free_symbols):
        reader.fail(path, f"'{clip(node.text)}' must be a constant (a number or "
                    "parameters), not depend on the state or t", node)
        return None
    number = value.subs(substitution)
    try:
        e = float(number)
    except (TypeError, ValueError):
        reader.fail(path, f"'{clip(node.text)}' has no numeric value", node)
        return None
    if not 0.0 <= e <= 1.0:
        reader.fail(path, f"the restitution must lie in [0, 1], got {e:.6g}"
                    + ("" if value.is_Number else f" ('{clip(node.text)}')"), node)
        return None
    return value
