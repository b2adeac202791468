"""The optional ``draw`` section: how `cdyn animate` draws the mechanism (declarative only).

.. code-block:: yaml

    draw:
      points:              # name: [x, y]; each a coordinate, a parameter or a number
        O: [0, 0]
        P1: [x1, y1]
        P2: [x2, y2]
      joints: [[O, P1], [P1, P2]]   # pairs of point names joined by a bar
      trace: [P2]                   # points whose path is drawn behind them

Nothing here is evaluated: a point's entries name coordinates (read from the result's q at
each frame), parameters (their values in the result) or are plain numbers (a fixed point).
The same :class:`DrawOptions` is what the command line's ``--points``/``--joints``/
``--trace`` make (:func:`cdyn.engine.figures.mechanism.from_command_line`).

A spec with indexed families may write its points, joints and traces as family templates
(``"P[i]": ["x[i]", "y[i]"]``, ``[P[i-1], P[i]]``, ``P[N]``: :mod:`.draw_templates`).
They are expanded where the run's ``--set`` values are known (`cdyn animate`, which passes
the spec's :class:`~.draw_templates.DrawFamilies`); reading a spec (`cdyn check`) checks
their form only.
"""

from __future__ import annotations

from dataclasses import dataclass

from cdyn.engine.spec.draw_templates import (
    DrawFamilies,
    draw_families,
    is_template,
    joint_pairs,
    point_family,
    references,
)
from cdyn.engine.spec.family_templates import TemplateError, parse_tree
from cdyn.engine.spec.reader import SpecReader
from cdyn.engine.spec.yaml_source import Node, parse_spec_text

#: Most points one drawing may have (each one is a marker per frame: a chain of 999
#: links and its pivot draw in well under a second per frame).
MAX_POINTS = 1000
SECTION = "draw"


@dataclass(frozen=True)
class DrawOptions:
    """What is drawn of the mechanism in each frame.

    Attributes
    ----------
    names : tuple of str, shape (P,)
        The points' names.
    points : tuple of (entry, entry), shape (P, 2)
        Each point's x and y: a coordinate or parameter name (str) or a number (float).
    joints : tuple of (int, int)
        Pairs of point indices joined by a bar.
    trace : tuple of int
        Indices of the points whose path is drawn.
    """

    names: tuple[str, ...]
    points: tuple[tuple[str | float, str | float], ...]
    joints: tuple[tuple[int, int], ...] = ()
    trace: tuple[int, ...] = ()


def read_draw(reader: SpecReader, coordinates: list[str] | tuple[str, ...],
              parameters, families: DrawFamilies | None = None) -> DrawOptions | None:
    """`draw`: points from coordinates/parameters/numbers, joints and traced points.

    Parameters
    ----------
    reader : SpecReader
        Problems are recorded there (field ``draw.points.P1[0]`` etc. with its line).
    coordinates : sequence of str
        The spec's coordinate names.
    parameters : iterable of str
        The spec's parameter names.
    families : DrawFamilies, optional
        The spec's families at the run's parameter values: family templates are expanded
        with them. Without, templates are checked for their form only.

    Returns
    -------
    DrawOptions or None
        None when the section is absent or has problems, or holds templates and no
        ``families`` are given.
    """
    node = reader.section(SECTION)
    if node is None:
        return None
    before = len(reader.problems)
    if not reader.expect_map(node, SECTION, ("points", "joints", "trace")):
        return None
    items = node.items
    if "points" not in items:
        # At the section's key line (its mapping starts at its first entry).
        reader.fail(SECTION, "needs 'points' (name: [x, y] for each drawn point)")
        return None
    draw = _Draw(reader, set(coordinates), set(parameters), families)
    names, points = draw.points(items["points"])
    index = {n: i for i, n in enumerate(names)}
    joints = []
    if "joints" in items:
        for k, pair in enumerate(_list(reader, items["joints"], "draw.joints")):
            field_name = f"draw.joints[{k}]"
            if pair.kind != "seq" or len(pair.items) != 2:
                reader.fail(field_name, "must be a pair of point names [A, B], got "
                            f"{pair.describe()}", pair)
                continue
            joints += draw.joint(pair, field_name, index)
    trace = []
    if "trace" in items:
        for k, ref in enumerate(_list(reader, items["trace"], "draw.trace")):
            trace += draw.refs(ref, f"draw.trace[{k}]", index)
    if len(names) > MAX_POINTS:
        reader.fail("draw.points", f"at most {MAX_POINTS} points, got {len(names)}",
                    items["points"])
    if len(reader.problems) > before or draw.deferred:
        return None
    return DrawOptions(tuple(names), tuple(points), tuple(joints), tuple(trace))


def read_draw_text(text: str, source: str, coordinates, parameters,
                   overrides: dict[str, str] | None = None) -> DrawOptions | None:
    """The ``draw`` section of a spec's YAML text alone (what a result file stores), its
    family templates expanded at ``overrides`` (the run's ``--set`` values).

    Parameters
    ----------
    parameters : dict of str to float, or iterable of str
        The run's parameter values (names alone: a spec without families).

    Raises
    ------
    SpecError
        For a malformed section, naming the field and its line in ``source``.
    """
    _, root = parse_spec_text(text, source)
    if root.kind != "map":
        return None
    values = parameters if isinstance(parameters, dict) else dict.fromkeys(parameters, 0.0)
    families = draw_families(root, source, dict(overrides or {}), coordinates, values) \
        if _has_templates(root.items.get(SECTION)) else None
    reader = SpecReader(root, source)
    draw = read_draw(reader, coordinates, list(values), families)
    reader.raise_problems()
    return draw


def _has_templates(node: Node | None) -> bool:
    """Whether a draw section writes a family template anywhere (key or entry)."""
    stack = [node] if node is not None else []
    while stack:
        node = stack.pop()
        if node.kind == "scalar" and is_template(node.text):
            return True
        if node.kind == "map":
            if any(is_template(k) for k in node.items):
                return True
            stack.extend(node.items.values())
        elif node.kind == "seq":
            stack.extend(node.items)
    return False


def _list(reader: SpecReader, node: Node, field_name: str) -> list[Node]:
    if node.kind != "seq":
        reader.fail(field_name, f"must be a list, got {node.describe()}", node)
        return []
    return list(node.items)


class _Draw:
    """The reading of one section's points, joints and traces (templates included)."""

    def __init__(self, reader: SpecReader, coordinates: set[str], parameters: set[str],
                 families: DrawFamilies | None):
        self.reader, self.coordinates, self.parameters = reader, coordinates, parameters
        self.families = families
        #: Whether a template was left for `cdyn animate` to expand (no families given).
        self.deferred = False

    def points(self, node: Node):
        reader = self.reader
        names: list[str] = []
        points: list[tuple] = []
        if not reader.expect_map(node, "draw.points", None):
            return names, points
        if not node.items:
            reader.fail("draw.points", "must name at least one point", node)
        if len(node.items) > MAX_POINTS:
            reader.fail("draw.points", f"at most {MAX_POINTS} points, got "
                        f"{len(node.items)}", node)
            return names, points
        for name, value in node.items.items():
            field_name = f"draw.points.{name}"
            if value.kind != "seq" or len(value.items) != 2:
                reader.fail(field_name, f"must be [x, y], got {value.describe()}"
                            + (f" of {len(value.items)}" if value.kind == "seq" else ""),
                            value)
                continue
            if is_template(name) or any(v.kind == "scalar" and is_template(v.text)
                                        for v in value.items):
                for point_name, point in self._family(name, value, field_name):
                    names.append(point_name)
                    points.append(point)
                continue
            entries = [self._entry(v, f"{field_name}[{j}]")
                       for j, v in enumerate(value.items)]
            if None not in entries:
                names.append(name)
                points.append((entries[0], entries[1]))
        return names, points

    def _family(self, name: str, value: Node, field_name: str) -> list:
        """The points of a template key (``P[i]``) or of a point whose entries are
        members (``O: [x[0], y[0]]``); checked for form only without families."""
        texts = [self.reader.string(v, f"{field_name}[{j}]") for j, v in
                 enumerate(value.items)]
        if None in texts:
            return []
        try:
            if self.families is None:
                for text in [*texts, name] if is_template(name) else texts:
                    parse_tree(text)
                self.deferred = True
                return []
            if is_template(name):
                return point_family(name, (texts[0], texts[1]), self.families)
            entries = [self.families.entry(text, field_name) for text in texts]
            return [(name, (entries[0], entries[1]))]
        except TemplateError as exc:
            self.reader.fail(field_name, str(exc), value)
            return []

    def _entry(self, node: Node, field_name: str) -> str | float | None:
        """A coordinate or parameter name, or a number."""
        reader = self.reader
        if node.kind == "scalar" and node.tag in ("int", "float"):
            return reader.number(node, field_name)
        text = reader.string(node, field_name)
        if text is None:
            return None
        text = text.strip()
        if text in self.coordinates:
            return text
        if text in self.parameters:
            reader.used.add(text)
            return text
        reader.fail(field_name, f"'{text}' is not a coordinate "
                    f"({', '.join(sorted(self.coordinates))}), a parameter or a number "
                    "(draw entries are names, not expressions)", node)
        return None

    def joint(self, pair: Node, field_name: str, index: dict[str, int]) -> list:
        texts = [self.reader.string(end, f"{field_name}[{j}]")
                 for j, end in enumerate(pair.items)]
        if None in texts:
            return []
        if not any(is_template(t) for t in texts):
            ends = [self._point_ref(end, t, f"{field_name}[{j}]", index)
                    for j, (end, t) in enumerate(zip(pair.items, texts, strict=True))]
            return [(ends[0], ends[1])] if None not in ends else []
        try:
            if self.families is None:
                for text in texts:
                    parse_tree(text)
                self.deferred = True
                return []
            return joint_pairs((texts[0], texts[1]), self.families, index)
        except TemplateError as exc:
            self.reader.fail(field_name, str(exc), pair)
            return []

    def refs(self, node: Node, field_name: str, index: dict[str, int]) -> list[int]:
        text = self.reader.string(node, field_name)
        if text is None:
            return []
        if not is_template(text):
            i = self._point_ref(node, text, field_name, index)
            return [] if i is None else [i]
        try:
            if self.families is None:
                parse_tree(text)
                self.deferred = True
                return []
            return references(text, self.families, index)
        except TemplateError as exc:
            self.reader.fail(field_name, str(exc), node)
            return []

    def _point_ref(self, node: Node, text: str, field_name: str,
                   index: dict[str, int]) -> int | None:
        if text.strip() not in index:
            if self.deferred:  # a name of a point family's member: known at animate time
                return None
            self.reader.fail(field_name, f"'{text}' is not a point of draw.points (points: "
                             f"{', '.join(index) or 'none'})", node)
            return None
        return index[text.strip()]
