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
"""

from __future__ import annotations

from dataclasses import dataclass

from cdyn.engine.spec.reader import SpecReader
from cdyn.engine.spec.yaml_source import Node, parse_spec_text

#: Most points one drawing may have (each one is a marker per frame).
MAX_POINTS = 200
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
              parameters) -> DrawOptions | None:
    """`draw`: points from coordinates/parameters/numbers, joints and traced points.

    Parameters
    ----------
    reader : SpecReader
        Problems are recorded there (field ``draw.points.P1[0]`` etc. with its line).
    coordinates : sequence of str
        The spec's coordinate names.
    parameters : iterable of str
        The spec's parameter names.

    Returns
    -------
    DrawOptions or None
        None when the section is absent or has problems.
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
    names, points = _points(reader, items["points"], set(coordinates), set(parameters))
    index = {n: i for i, n in enumerate(names)}
    joints = []
    if "joints" in items:
        for k, pair in enumerate(_list(reader, items["joints"], "draw.joints")):
            field_name = f"draw.joints[{k}]"
            if pair.kind != "seq" or len(pair.items) != 2:
                reader.fail(field_name, "must be a pair of point names [A, B], got "
                            f"{pair.describe()}", pair)
                continue
            ends = [_point_ref(reader, end, f"{field_name}[{j}]", index)
                    for j, end in enumerate(pair.items)]
            if None not in ends:
                joints.append((ends[0], ends[1]))
    trace = []
    if "trace" in items:
        for k, ref in enumerate(_list(reader, items["trace"], "draw.trace")):
            i = _point_ref(reader, ref, f"draw.trace[{k}]", index)
            if i is not None:
                trace.append(i)
    if len(reader.problems) > before:
        return None
    return DrawOptions(tuple(names), tuple(points), tuple(joints), tuple(trace))


def read_draw_text(text: str, source: str, coordinates, parameters) -> DrawOptions | None:
    """The ``draw`` section of a spec's YAML text alone (what a result file stores).

    Raises
    ------
    SpecError
        For a malformed section, naming the field and its line in ``source``.
    """
    _, root = parse_spec_text(text, source)
    if root.kind != "map":
        return None
    reader = SpecReader(root, source)
    draw = read_draw(reader, coordinates, parameters)
    reader.raise_problems()
    return draw


def _list(reader: SpecReader, node: Node, field_name: str) -> list[Node]:
    if node.kind != "seq":
        reader.fail(field_name, f"must be a list, got {node.describe()}", node)
        return []
    return list(node.items)


def _points(reader: SpecReader, node: Node, coordinates: set[str], parameters: set[str]):
    names: list[str] = []
    points: list[tuple] = []
    if not reader.expect_map(node, "draw.points", None):
        return names, points
    if not node.items:
        reader.fail("draw.points", "must name at least one point", node)
    if len(node.items) > MAX_POINTS:
        reader.fail("draw.points", f"at most {MAX_POINTS} points, got {len(node.items)}",
                    node)
        return names, points
    for name, value in node.items.items():
        field_name = f"draw.points.{name}"
        if value.kind != "seq" or len(value.items) != 2:
            reader.fail(field_name, f"must be [x, y], got {value.describe()}"
                        + (f" of {len(value.items)}" if value.kind == "seq" else ""), value)
            continue
        entries = [_entry(reader, v, f"{field_name}[{j}]", coordinates, parameters)
                   for j, v in enumerate(value.items)]
        if None not in entries:
            names.append(name)
            points.append((entries[0], entries[1]))
    return names, points


def _entry(reader: SpecReader, node: Node, field_name: str, coordinates: set[str],
           parameters: set[str]) -> str | float | None:
    """A coordinate or parameter name, or a number."""
    if node.kind == "scalar" and node.tag in ("int", "float"):
        return reader.number(node, field_name)
    text = reader.string(node, field_name)
    if text is None:
        return None
    text = text.strip()
    if text in coordinates:
        return text
    if text in parameters:
        reader.used.add(text)
        return text
    reader.fail(field_name, f"'{text}' is not a coordinate ({', '.join(sorted(coordinates))})"
                ", a parameter or a number (draw entries are names, not expressions)", node)
    return None


def _point_ref(reader: SpecReader, node: Node, field_name: str,
               index: dict[str, int]) -> int | None:
    text = reader.string(node, field_name)
    if text is None:
        return None
    if text.strip() not in index:
        reader.fail(field_name, f"'{text}' is not a point of draw.points (points: "
                    f"{', '.join(index) or 'none'})", node)
        return None
    return index[text.strip()]
