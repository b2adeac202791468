"""Which coordinates are points of the mechanism and which points are joined.

From the command line (``--points "x1,y1;x2,y2" --pivot 0,0 --joints "0-1,1-2"
--trace 2``) or from the ``draw`` section of the spec a result file stores
(:mod:`cdyn.engine.spec.draw_section`); both give a
:class:`~cdyn.engine.spec.draw_section.DrawOptions`, which :func:`positions` evaluates on a
run's samples.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.spec.draw_section import MAX_POINTS, DrawOptions, read_draw_text
from cdyn.engine.spec.draw_templates import (
    DrawFamilies,
    draw_families,
    is_template,
    joint_pairs,
    point_family,
    references,
)
from cdyn.engine.spec.family_templates import TemplateError, split_items
from cdyn.engine.spec.yaml_source import parse_spec_text

COMMAND = "animate"


def from_command_line(points: str, joints: str, pivot: str, trace: str,
                      coordinates: list[str], parameters: dict,
                      families: DrawFamilies | None = None) -> DrawOptions:
    """A drawing from the ``--points``, ``--joints``, ``--pivot`` and ``--trace`` texts.

    The pivot (a fixed point ``X,Y``), when given, is point 0 (named ``O``), the
    ``--points`` follow as 1, 2, ... (named ``P1``, ``P2``, ...; without a pivot they
    are 0, 1, ..., named ``P0``, ...); joints and traces name points by index or name.
    One piece of ``--points`` may be a family template (``x[i],y[i]``, with
    ``families``): its points are named like the members, ``P1`` .. ``PN``, and ``P0``
    when the spec's `boundary` fixes ``x[0]`` and ``y[0]`` (the chain's pivot); joints
    and traces may then be templates too (``P[i-1]-P[i]``, ``P[N]``).

    Raises
    ------
    UsageError
        Naming the option and the piece of it that is wrong.
    """
    names: list[str] = []
    entries: list[tuple] = []
    if pivot.strip():
        names.append("O")
        entries.append(_pair(pivot, "--pivot", coordinates, parameters, numbers_only=True))
    family_done = False
    for piece in (p for p in points.split(";") if p.strip()):
        if is_template(piece):
            if family_done and _free(piece, _need(families, "--points", piece)):
                raise UsageError(f"{COMMAND}: --points: at most one family template "
                                 "(name more families in the spec's draw: section)")
            expanded = _template_points(piece, _need(families, "--points", piece),
                                        f"P{len(names)}")
            family_done = family_done or len(expanded) > 1 or \
                expanded[0][0] != f"P{len(names)}"
        else:
            expanded = [(f"P{len(names)}", _pair(piece, "--points", coordinates,
                                                 parameters))]
        for name, entry in expanded:
            if name in names:
                raise UsageError(f"{COMMAND}: --points: two points are named {name} (a "
                                 "family's member and a point by its position): name "
                                 "them in the spec's draw: section")
            names.append(name)
            entries.append(entry)
    if len(names) == (1 if pivot.strip() else 0):
        raise UsageError(f"{COMMAND}: --points: no points given (e.g. --points "
                         "\"x1,y1;x2,y2\", each a pair of coordinates, parameters or numbers)")
    if len(entries) > MAX_POINTS:
        raise UsageError(f"{COMMAND}: --points: at most {MAX_POINTS} points, got "
                         f"{len(entries)}")
    index = {n: i for i, n in enumerate(names)}
    pairs = []
    for piece in (p.strip() for p in split_items(joints) if p.strip()):
        a, b = _ends(piece)
        if is_template(a) or is_template(b):
            pairs += _templated(lambda f, a=a, b=b: joint_pairs((a, b), f, index),
                                families, "--joints", piece)
        else:
            pairs.append((_ref(a, "--joints", index), _ref(b, "--joints", index)))
    traced = []
    for piece in (p.strip() for p in split_items(trace) if p.strip()):
        traced += _templated(lambda f, p=piece: references(p, f, index), families,
                             "--trace", piece) if is_template(piece) else \
            [_ref(piece, "--trace", index)]
    return DrawOptions(tuple(names), tuple(entries), tuple(pairs), tuple(traced))


def _need(families: DrawFamilies | None, option: str, piece: str) -> DrawFamilies:
    if families is None:
        raise UsageError(f"{COMMAND}: {option}: '{piece.strip()}' is a family template, "
                         "but the run's spec has no indexed families (no `indices`)")
    return families


def _templated(expand, families: DrawFamilies | None, option: str, piece: str) -> list:
    try:
        return expand(_need(families, option, piece))
    except TemplateError as exc:
        raise UsageError(f"{COMMAND}: {option}: {exc}") from None


def _free(piece: str, families: DrawFamilies) -> bool:
    """Whether a ``--points`` piece uses an index (stands for several points)."""
    try:
        return any(families.template(t).free for t in split_items(piece.strip()))
    except TemplateError as exc:
        raise UsageError(f"{COMMAND}: --points: {exc}") from None


def _template_points(piece: str, families: DrawFamilies, position: str
                     ) -> list[tuple[str, tuple]]:
    """The points of one ``--points`` template ``x[i],y[i]``: the family ``P`` over the
    indices the two entries use (a piece of members alone, ``x[N],y[N]``, is one point
    named by its ``position``)."""
    items = split_items(piece.strip())
    if len(items) != 2 or not all(items):
        raise UsageError(f"{COMMAND}: --points: expected X,Y, got '{piece.strip()}'")

    def expand(f: DrawFamilies):
        free = set().union(*(f.template(t).free for t in items))
        used = [n for n in f.indices if n in free]
        if not used:
            return [(position, tuple(f.entry(t, "--points") for t in items))]
        return point_family(f"P[{', '.join(used)}]", (items[0], items[1]), f)

    return _templated(expand, families, "--points", piece)


def _ends(piece: str) -> tuple[str, str]:
    """``A-B`` split at its first '-' outside brackets (``P[i-1]-P[i]``)."""
    depth = 0
    for k, ch in enumerate(piece):
        depth += ch == "["
        depth -= ch == "]"
        if ch == "-" and depth == 0:
            return piece[:k].strip(), piece[k + 1:].strip()
    raise UsageError(f"{COMMAND}: --joints: expected pairs A-B separated by commas "
                     f"(points by index or name), got '{piece}'")


def families_of(spec_text: str, source: str, overrides: dict, coordinates: list[str],
                parameters: dict) -> DrawFamilies | None:
    """The families of the spec a result stores, at the run's ``--set`` values (None for
    a spec without them)."""
    if not spec_text:
        return None
    _, root = parse_spec_text(spec_text, source)
    return draw_families(root, source, overrides, coordinates, parameters)


def from_result(spec_text: str, source: str, coordinates: list[str],
                parameters: dict, overrides: dict | None = None) -> DrawOptions | None:
    """The ``draw`` section of the spec a result stores (None without one), its family
    templates expanded at the run's ``overrides``.

    Raises
    ------
    SpecError
        A malformed section, with the field and its line in the spec.
    """
    if not spec_text:
        return None
    return read_draw_text(spec_text, source, coordinates, dict(parameters),
                          dict(overrides or {}))


def positions(draw: DrawOptions, names: list[str], q: np.ndarray,
              parameters: dict) -> np.ndarray:
    """The points' positions at each sample.

    Parameters
    ----------
    draw : DrawOptions
    names : list of str
        The run's coordinate names (the columns of ``q``).
    q : ndarray, shape (N, n)
    parameters : dict of str to float

    Returns
    -------
    ndarray, shape (N, P, 2)
    """
    out = np.empty((q.shape[0], len(draw.points), 2))
    for i, point in enumerate(draw.points):
        for j, entry in enumerate(point):
            if isinstance(entry, str) and entry in names:
                out[:, i, j] = q[:, names.index(entry)]
            elif isinstance(entry, str):
                out[:, i, j] = float(parameters[entry])
            else:
                out[:, i, j] = float(entry)
    return out


def _pair(text: str, option: str, coordinates: list[str], parameters: dict,
          numbers_only: bool = False) -> tuple:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 2 or not all(parts):
        raise UsageError(f"{COMMAND}: {option}: expected X,Y, got '{text.strip()}'")
    out = []
    for part in parts:
        try:
            value = float(part)
        except ValueError:
            value = None
        if value is not None and np.isfinite(value):
            out.append(value)
        elif not numbers_only and (part in coordinates or part in parameters):
            out.append(part)
        else:
            want = "a number" if numbers_only else (
                f"a coordinate ({', '.join(coordinates)}), a parameter or a number")
            raise UsageError(f"{COMMAND}: {option}: '{part}' is not {want}")
    return tuple(out)


def _ref(text: str, option: str, index: dict[str, int]) -> int:
    text = text.strip()
    if text in index:
        return index[text]
    try:
        i = int(text)
    except ValueError:
        i = -1
    if not 0 <= i < len(index):
        raise UsageError(f"{COMMAND}: {option}: '{text}' is not a point (points 0-"
                         f"{len(index) - 1}: {', '.join(index)})")
    return i
