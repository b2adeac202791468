"""The measurements a fit reads: a CSV file or a cdyn run result, checked against the spec.

A CSV file has a header row naming its columns: ``t`` and any of the spec's coordinates
(``x``), velocities (``x_dot``), invariants and definitions; a missing value is an empty
cell or ``nan`` (lines starting with ``#`` are comments). A run result (``.h5``) gives
its coordinates and velocities at its samples. Bad data is refused with the column and
the row named (exit 2): an unknown column, a value that is no number, NaN in t, t not
increasing, t outside the spec's [t_start, t_end].
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError

#: Cell texts read as a missing value.
MISSING = ("", "nan", "NaN", "NAN", "NA", "na")


@dataclass
class Measurements:
    """Data of a fit.

    Attributes
    ----------
    t : ndarray (M,)
        Strictly increasing times.
    columns : list of str
        The measured quantities (coordinates, ``x_dot``, invariants, definitions).
    values : ndarray (M, C)
        NaN where a value is missing.
    source : str
    """

    t: np.ndarray
    columns: list[str]
    values: np.ndarray
    source: str
    #: Where each row is: its line in a CSV file, its sample (1-based) in a result.
    lines: list[int] | None = None
    #: "line" (CSV) or "sample" (a run result): what ``lines`` counts.
    row_kind: str = "line"


def known_columns(spec) -> list[str]:
    """The names a data column may have: coordinates, velocities, invariants,
    definitions."""
    coords = list(spec.coordinates)
    return coords + [c + "_dot" for c in coords] + list(spec.invariants) + \
        [d for d in spec.definitions if d not in spec.invariants]


def read_measurements(path: Path, spec) -> Measurements:
    """The measurements of ``path`` (CSV or a run result), checked against ``spec``.

    Raises
    ------
    UsageError
        An unreadable file or bad data, naming the column and the row.
    """
    path = Path(path)
    if path.suffix.lower() in (".h5", ".hdf5", ".nc"):
        data = _read_result(path)
    else:
        data = _read_csv(path)
    _check(data, spec)
    return data


def _read_csv(path: Path) -> Measurements:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"--data: cannot read {path}: {exc.strerror}") from None
    rows = [(i + 1, row) for i, row in enumerate(csv.reader(text.splitlines()))
            if row and not row[0].lstrip().startswith("#")]
    if not rows:
        raise UsageError(f"--data: {path}: no header row (expected t and measured columns)")
    header_line, header = rows[0]
    names = [h.strip() for h in header]
    if "t" not in names:
        raise UsageError(f"--data: {path}: line {header_line}: no column 't' (columns: "
                         f"{', '.join(names)})")
    for j, name in enumerate(names):
        if not name or names.index(name) != j:
            raise UsageError(f"--data: {path}: line {header_line}: column {j + 1} "
                             f"{'has no name' if not name else f'{name!r} repeats'}")
    table = np.full((len(rows) - 1, len(names)), np.nan)
    lines = []
    for r, (line, row) in enumerate(rows[1:]):
        lines.append(line)
        if len(row) > len(names):
            raise UsageError(f"--data: {path}: line {line}: {len(row)} values for "
                             f"{len(names)} columns")
        for j, cell in enumerate(row):
            cell = cell.strip()
            if cell in MISSING:
                continue
            try:
                table[r, j] = float(cell)
            except ValueError:
                raise UsageError(f"--data: {path}: column {names[j]!r}, line {line}: "
                                 f"{cell!r} is no number") from None
    it = names.index("t")
    others = [j for j in range(len(names)) if j != it]
    return Measurements(table[:, it], [names[j] for j in others], table[:, others],
                        str(path), lines)


def _read_result(path: Path) -> Measurements:
    from cdyn.engine.io.hdf5 import open_result

    with open_result(path, "cdyn.run", "fit --data") as f:
        names = [n.decode() if isinstance(n, bytes) else str(n)
                 for n in f["q"].attrs.get("names", [])]
        t, q, q_dot = f["t"][()], f["q"][()], f["q_dot"][()]
    return Measurements(t, names + [c + "_dot" for c in names], np.hstack([q, q_dot]),
                        str(path), list(range(1, len(t) + 1)), "sample")


def _check(data: Measurements, spec) -> None:
    """Refuse bad data (see the module), naming the column and the row."""
    where = data.lines or list(range(1, len(data.t) + 1))
    kind = data.row_kind
    allowed = known_columns(spec)
    for name in data.columns:
        if name not in allowed:
            raise UsageError(f"--data: {data.source}: unknown column {name!r} (header): "
                             f"the spec has {', '.join(allowed)}")
    if not data.columns:
        raise UsageError(f"--data: {data.source}: no measured column besides t")
    if len(data.t) == 0:
        raise UsageError(f"--data: {data.source}: no data rows")
    t0, t1 = spec.simulate.t_start, spec.simulate.t_end
    for i, t in enumerate(data.t):
        if math.isnan(t):
            raise UsageError(f"--data: {data.source}: column 't', {kind} {where[i]}: t is "
                             "missing (NaN)")
        if i and not t > data.t[i - 1]:
            raise UsageError(f"--data: {data.source}: column 't', {kind} {where[i]}: t = "
                             f"{t:g} does not increase (the row before has "
                             f"{data.t[i - 1]:g})")
        if not t0 <= t <= t1:
            raise UsageError(f"--data: {data.source}: column 't', {kind} {where[i]}: t = "
                             f"{t:g} is outside the spec's span [{t0:g}, {t1:g}] "
                             "(simulate.t_start, simulate.t_end)")
    for j, name in enumerate(data.columns):
        if not np.isfinite(data.values[:, j]).any():
            raise UsageError(f"--data: {data.source}: column {name!r} has no value")
        bad = np.flatnonzero(np.isinf(data.values[:, j]))
        if len(bad):
            raise UsageError(f"--data: {data.source}: column {name!r}, {kind} "
                             f"{where[bad[0]]}: the value is infinite")
