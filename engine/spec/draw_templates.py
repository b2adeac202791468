"""Family templates in the drawing of `cdyn animate`: one entry for every point of a chain.

A spec whose coordinates are an indexed family (``coordinates: ["x[i], y[i]"]``, members
x1, y1, ..., xN, yN; see docs/spec-reference.md, indexed families) is drawn with templates
instead of N names:

.. code-block:: yaml

    draw:
      points:
        "P[i]": ["x[i]", "y[i]"]      # P1 .. PN, and P0 = (x[0], y[0]) from `boundary`
      joints: [["P[i-1]", "P[i]"]]    # one bar per value of i: P0-P1, ..., P(N-1)-PN
      trace: ["P[N]"]

A point family ``P[i]`` has one point per value of its indices (named like family
members: P1, P2, ..., P1_2 for two subscripts); its entries are rendered by the family
templates of :mod:`.family_templates` against the spec's `indices`, families and
`boundary` at the run's ``--set`` values. Along a one-subscript, non-periodic index the
point just outside the range whose entries all have boundary values is drawn too: the
chain's pivot ``boundary: {"x[0]": 0, "y[0]": 0}`` is P0. A boundary value must be fixed
(a number, a parameter, or an expression of parameters); the drawing is not evaluated in
time. A joint or trace entry that uses an index stands for one entry per value; a member
of a periodic point family wraps around (the ring's ``[P[i], P[i+1]]`` closes it).

The scope (indices, families, boundary) is read by the family expansion's own stages
(:mod:`.families`), so a template here means what it means in the rest of the spec.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field

from cdyn.engine.errors import ExpressionError
from cdyn.engine.spec.families import _Expansion
from cdyn.engine.spec.family_templates import (
    Family,
    Scope,
    Template,
    TemplateError,
    split_items,
)
from cdyn.engine.spec.reader import SpecReader
from cdyn.engine.spec.yaml_source import Node

_DECLARATION_RE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_]*)\s*\[(.*)\]\s*$", re.DOTALL)


def is_template(text: str) -> bool:
    """Whether a draw entry is a template (it subscripts a family)."""
    return "[" in text


@dataclass
class DrawFamilies:
    """The spec's families as a drawing's templates see them.

    Attributes
    ----------
    scope : Scope
        Families (the spec's and the drawing's point families), boundary rules and the
        parameter values (``--set`` applied).
    indices : dict of str to (range, bool)
        Each declared index's values and whether it is periodic.
    coordinates, parameters : set of str
        The run's coordinate and parameter names (what an entry may name).
    values : dict of str to float
        The run's parameter values (a boundary value's expression is evaluated with them).
    """

    scope: Scope
    indices: dict[str, tuple[range, bool]]
    coordinates: set[str]
    parameters: set[str]
    values: dict[str, float] = field(default_factory=dict)

    def template(self, text: str) -> Template:
        return Template(text, set(self.indices), self.scope)

    def entry(self, text: str, label: str) -> str | float:
        """One entry with members but no free index (``x[0]``, ``y[N]``), rendered."""
        return _entry(self.template(text), {}, self, label)

    def bindings(self, names: list[str]):
        """Every binding of ``names`` (declared indices), the first slowest."""
        for combo in itertools.product(*(self.indices[n][0] for n in names)):
            yield dict(zip(names, combo, strict=True))


def draw_families(root: Node, source: str, overrides: dict[str, str], coordinates,
                  parameters: dict) -> DrawFamilies | None:
    """The indices, families and boundary of the spec ``root`` (as written, families not
    expanded) at ``overrides``; None for a root that is not a mapping.

    Parameters
    ----------
    coordinates : sequence of str
        The run's (expanded) coordinate names.
    parameters : dict of str to float
        The run's parameter values.

    Raises
    ------
    SpecError
        When the families themselves are refused (not for a spec that ran).
    """
    if root.kind != "map":
        return None
    reader = SpecReader(root, source)
    expansion = _Expansion(reader, dict(overrides))
    expansion._read_indices()
    expansion.coordinates = expansion._declare_families()
    expansion._read_boundary()
    reader.raise_problems()
    indices = {name: (index.values, index.periodic)
               for name, index in expansion.indices.items()}
    return DrawFamilies(expansion.scope, indices, set(coordinates), set(parameters),
                        {k: float(v) for k, v in parameters.items()})


def point_family(key: str, entries: tuple[str, str], families: DrawFamilies
                 ) -> list[tuple[str, tuple]]:
    """The points ``key`` (``P[i]``) with entries ``[x, y]`` stands for: (name, (x, y))
    in index order, with the boundary points before and after (see the module).

    Raises
    ------
    TemplateError
        A malformed key, an unknown index, an entry that is not a coordinate, a
        parameter or a fixed number.
    """
    match = _DECLARATION_RE.match(key)
    if match is None:
        raise TemplateError(f"expected a point family NAME[i] over declared indices, got "
                            f"'{key}'")
    name, subscripts = match.group(1), [s.strip() for s in split_items(match.group(2))]
    unknown = [s for s in subscripts if s not in families.indices]
    if unknown or len(set(subscripts)) < len(subscripts):
        raise TemplateError(f"'{unknown[0] if unknown else subscripts[0]}' is not a "
                            "declared index (once each): a point family's subscripts are "
                            f"the names of `indices` ({', '.join(families.indices)})")
    if name in families.scope.families:
        raise TemplateError(f"'{name}' is already a family of the spec")
    templates = [families.template(text) for text in entries]
    points = []
    for bindings in families.bindings(subscripts):
        values = tuple(bindings[s] for s in subscripts)
        label = f"{name}[{', '.join(map(str, values))}]"
        points.append((name + "_".join(map(str, values)),
                       tuple(_entry(t, bindings, families, label) for t in templates)))
    ranges = [(families.indices[s][0].start, families.indices[s][0].stop - 1)
              for s in subscripts]
    periodic = [families.indices[s][1] for s in subscripts]
    if len(subscripts) == 1 and not periodic[0]:
        lo, hi = ranges[0]
        before = _boundary_point(name, templates, subscripts[0], lo - 1, families)
        after = _boundary_point(name, templates, subscripts[0], hi + 1, families)
        points = before + points + after
        ranges = [(lo - len(before), hi + len(after))]
    families.scope.families[name] = Family(name, "point", tuple(ranges), tuple(periodic))
    return points


def _boundary_point(name: str, templates: list[Template], index: str, value: int,
                    families: DrawFamilies) -> list[tuple[str, tuple]]:
    """The point at ``index = value`` (outside the range) when every entry has a fixed
    boundary value there, else none."""
    try:
        entries = tuple(_entry(t, {index: value}, families, f"{name}[{value}]")
                        for t in templates)
    except TemplateError:
        return []
    if value < 0 or any(isinstance(e, str) and e in families.coordinates for e in entries):
        return []
    return [(f"{name}{value}", entries)]


def _entry(template: Template, bindings: dict[str, int], families: DrawFamilies,
           label: str) -> str | float:
    """One entry rendered: a coordinate or parameter name, or a number (a boundary value,
    an expression of parameters, evaluated)."""
    text = template.render(bindings, families.scope).strip()
    bare = text
    while bare.startswith("(") and bare.endswith(")"):
        bare = bare[1:-1].strip()
    if bare in families.coordinates or bare in families.parameters:
        return bare
    from cdyn.engine.spec.expressions import parse_expression

    try:
        value = parse_expression(bare, {k: _number(v) for k, v in families.values.items()})
        return float(value)
    except (ExpressionError, TypeError, ValueError):
        raise TemplateError(f"{label}: {template.text} is '{bare}', which is not a "
                            "coordinate, a parameter or a fixed number (a drawing is not "
                            "evaluated in time)") from None


def _number(value: float):
    import sympy as sp

    return sp.Float(value)


def references(text: str, families: DrawFamilies, names: dict[str, int]) -> list[int]:
    """The points a joint's end or a trace entry names: a point's name, a member
    ``P[N]``, or a template ``P[i]`` (one per value of its indices, in index order).

    Raises
    ------
    TemplateError
        For a member that is not a point of the drawing.
    """
    text = text.strip()
    if text in names:
        return [names[text]]
    if not is_template(text):
        raise TemplateError(f"'{text}' is not a point (points: {', '.join(names)})")
    template = families.template(text)
    free = [n for n in families.indices if n in template.free]
    out = []
    for bindings in families.bindings(free):
        point = template.render(bindings, families.scope).strip()
        if point not in names:
            raise TemplateError(f"{text} at {_binding(bindings)} is '{point}', not a point "
                                f"of the drawing ({_span(names)})")
        out.append(names[point])
    return out


def joint_pairs(ends: tuple[str, str], families: DrawFamilies, names: dict[str, int]
                ) -> list[tuple[int, int]]:
    """The bars a pair ``[A, B]`` stands for: one per value of the indices either uses
    (``[P[i-1], P[i]]``: P0-P1, ..., P(N-1)-PN)."""
    templates = [families.template(e.strip()) if is_template(e) else None for e in ends]
    free = [n for n in families.indices if any(t is not None and n in t.free
                                               for t in templates)]
    pairs = []
    for bindings in families.bindings(free):
        picked = []
        for end, template in zip(ends, templates, strict=True):
            point = end.strip() if template is None else \
                template.render(bindings, families.scope).strip()
            if point not in names:
                where = f" at {_binding(bindings)}" if bindings else ""
                raise TemplateError(f"{end.strip()}{where} is '{point}', not a point of "
                                    f"the drawing ({_span(names)})")
            picked.append(names[point])
        pairs.append((picked[0], picked[1]))
    return pairs


def _binding(bindings: dict[str, int]) -> str:
    return ", ".join(f"{k}={v}" for k, v in bindings.items())


def _span(names: dict[str, int]) -> str:
    listed = list(names)
    return ", ".join(listed) if len(listed) <= 6 else \
        f"{', '.join(listed[:3])}, ..., {', '.join(listed[-2:])}"
