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

COMMAND = "animate"


def from_command_line(points: str, joints: str, pivot: str, trace: str,
                      coordinates: list[str], parameters: dict) -> DrawOptions:
    """A drawing from the ``--points``, ``--joints``, ``--pivot`` and ``--trace`` texts.

    The pivot (a fixed point ``X,Y``), when given, is point 0 (named ``O``), the
    ``--points`` follow as 1, 2, ... (named ``P1``, ``P2``, ...; without a pivot they
    are 0, 1, ..., named ``P0``, ...); joints and traces name points by index or name.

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
    for piece in (p for p in points.split(";") if p.strip()):
        names.append(f"P{len(names)}")
        entries.append(_pair(piece, "--points", coordinates, parameters))
    if len(names) == (1 if pivot.strip() else 0):
        raise UsageError(f"{COMMAND}: --points: no points given (e.g. --points "
                         "\"x1,y1;x2,y2\", each a pair of coordinates, parameters or numbers)")
    if len(entries) > MAX_POINTS:
        raise UsageError(f"{COMMAND}: --points: at most {MAX_POINTS} points, got "
                         f"{len(entries)}")
    index = {n: i for i, n in enumerate(names)}
    pairs = []
    for piece in (p.strip() for p in joints.split(",") if p.strip()):
        a, sep, b = piece.partition("-")
        if not sep:
            raise UsageError(f"{COMMAND}: --joints: expected pairs A-B separated by commas "
                             f"(points by index or name), got '{piece}'")
        pairs.append((_ref(a, "--joints", index), _ref(b, "--joints", index)))
    traced = tuple(_ref(p, "--trace", index) for p in trace.split(",") if p.strip())
    return DrawOptions(tuple(names), tuple(entries), tuple(pairs), traced)


def from_result(spec_text: str, source: str, coordinates: list[str],
                parameters: dict) -> DrawOptions | None:
    """The ``draw`` section of the spec a result stores (None without one).

    Raises
    ------
    SpecError
        A malformed section, with the field and its line in the spec.
    """
    if not spec_text:
        return None
    return read_draw_text(spec_text, source, coordinates, list(parameters))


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
