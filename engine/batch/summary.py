"""A sweep's summary files: ``summary.h5`` and ``summary.csv``, written by the driver alone,
and :func:`read_summary` for the stability map and other readers.

One row per finished task with its inputs, status, message, drift metrics, cost, for
equilibria tasks the number of equilibrium sets by stability verdict and, for a spec with
`events`, the number of events the task's run found (all, and of each kind).
"""

from __future__ import annotations

import csv
import io
import json
from collections import Counter
from pathlib import Path

import numpy as np

from cdyn.engine import __version__
from cdyn.engine.batch.plan import SweepPlan
from cdyn.engine.batch.tasks import FORMAT, FORMAT_VERSION, Task
from cdyn.engine.errors import UsageError
from cdyn.engine.io.hdf5 import write_text_atomic
from cdyn.engine.io.records import read_table, write_table

SUMMARY_H5 = "summary.h5"
SUMMARY_CSV = "summary.csv"
#: Text columns of the summary, shape (N,) each, in file order.
TEXT_COLUMNS = ("file", "spec", "task", "status", "message")
#: Groups of float columns (NaN where a task has no value).
GROUPS = ("inputs", "metrics", "cost", "verdicts", "events")
#: CSV columns of these groups carry their bare name; a verdict count is "n VERDICT".
_BARE_CSV_GROUPS = ("inputs", "metrics", "cost")


def _columns(rows: list[dict], group: str, first: list[str] = ()) -> list[str]:
    """Column names of ``group``: ``first`` (the swept names, in plan order), then the
    others sorted (rows read back from result files have their keys sorted, so the order of
    arrival must not decide the layout)."""
    names = {k for r in rows for k in r.get(group, {})}
    return [k for k in first if k in names] + sorted(names - set(first))


def _attrs(rows: list[dict], tasks: list[Task], plan: SweepPlan | None, executor: str,
           complete: bool) -> dict:
    """Root attributes: format, the plan (swept names, samples, seed, task kind), counts,
    and ``all_done``."""
    first = tasks[0] if tasks else None
    return {
        "format": FORMAT, "format_version": FORMAT_VERSION, "cdyn_version": __version__,
        "task": plan.task if plan else (first.kind if first else "run"),
        "swept": json.dumps(list(plan.names) if plan else []),
        "grid": json.dumps({v.name: list(v.values) for v in plan.grid} if plan else {}),
        "random": json.dumps({v.name: str(v.distribution) for v in plan.random}
                             if plan else {}),
        "offsets": json.dumps([v.name for v in (*plan.grid, *plan.random) if v.offset]
                              if plan else []),
        "samples": plan.samples if plan else 1,
        "seed": -1 if plan is None or plan.seed is None else int(plan.seed),
        "n_tasks": len(tasks), "n_rows": len(rows), "all_done": bool(complete),
        "counts": {str(k): v for k, v in Counter(r["status"] for r in rows).items()},
        "executor": executor,
        "spec_name": first.spec_name if first else "",
        "spec_text": first.spec_text if first and len({t.spec_text for t in tasks}) == 1
        else "",
    }


def write_summary(folder: Path, rows: list[dict], tasks: list[Task], plan: SweepPlan | None,
                  executor: str, complete: bool) -> None:
    """Write ``summary.h5`` and ``summary.csv`` atomically (the driver alone does).

    summary.h5 layout: datasets ``index`` (int), ``file``, ``spec``, ``status``,
    ``message`` (strings), ``resumed`` (bool), each shape (N,); groups ``inputs``,
    ``metrics``, ``cost``, ``verdicts`` and ``events`` (``count``, ``record``, ``stop``:
    a spec with `events`) with one float dataset of shape (N,) per column (NaN where a
    task has no value). Root attributes: format, the plan (swept
    names, samples, seed, task kind), counts, and ``all_done`` (False after an interrupt:
    some tasks have no row).
    """
    order = list(tasks[0].inputs()) if tasks else []
    groups = {g: _columns(rows, g, order if g == "inputs" else ()) for g in GROUPS}
    columns = {"index": np.array([r["index"] for r in rows], dtype=np.int64)}
    columns.update({key: [str(r.get(key, "")) for r in rows] for key in TEXT_COLUMNS})
    columns["resumed"] = np.array([bool(r.get("resumed")) for r in rows])
    values = {group: {name: np.array([float(r.get(group, {}).get(name, np.nan))
                                      for r in rows], dtype=float) for name in names}
              for group, names in groups.items()}
    units = plan.units if plan else {}
    attrs = _attrs(rows, tasks, plan, executor, complete)
    if units:
        attrs["input_units"] = json.dumps(units, sort_keys=True)
    write_table(folder / SUMMARY_H5, attrs, columns, values,
                column_attrs={f"inputs/{k}": {"units": u} for k, u in units.items()})
    _write_csv(folder / SUMMARY_CSV, rows, groups)


def _write_csv(path: Path, rows: list[dict], groups: dict[str, list[str]]) -> None:
    fixed = ["index", *TEXT_COLUMNS, "resumed"]
    header = list(fixed)
    keys = []
    for group, names in groups.items():
        for name in names:
            column = name if group in _BARE_CSV_GROUPS else _counted(group, name)
            if column in header:
                column = f"{group}.{name}"
            header.append(column)
            keys.append((group, name))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for r in rows:
        values = [r.get(k, "") for k in fixed]
        values += [_csv_number(r.get(g, {}).get(n)) for g, n in keys]
        writer.writerow(values)
    write_text_atomic(path, buf.getvalue())


def _counted(group: str, name: str) -> str:
    """The CSV column of a count: ``n stable`` (a verdict), ``n events`` (all the events),
    ``n record events`` (the events of one kind)."""
    if group == "events":
        return "n events" if name == "count" else f"n {name} events"
    return f"n {name}"


def _csv_number(value) -> str:
    return "" if value is None else repr(float(value))


def read_summary(path: Path) -> dict:
    """Read a ``summary.h5`` (or the folder holding it) into plain Python/numpy data.

    Returns
    -------
    dict
        ``attrs`` (dict), ``path``, ``index``/``status``/``message``/``file``/``spec``/
        ``task`` (arrays, shape (N,)) and ``inputs``/``metrics``/``cost``/``verdicts``/
        ``events`` (dicts of name -> array (N,); ``events`` empty for a summary written
        before it had the group, or of a spec without events).

    Raises
    ------
    UsageError
        Not a sweep folder or summary file.
    """
    path = Path(path)
    if path.is_dir():
        path = path / SUMMARY_H5
    try:
        table = read_table(path, FORMAT)
    except OSError:
        raise UsageError(f"{path}: cannot read a sweep summary (run cdyn sweep first)") from None
    if table is None:
        raise UsageError(f"{path}: not a cdyn sweep summary")
    columns = table["columns"]
    out = {"attrs": table["attrs"], "path": path, "index": columns["index"]}
    out.update({key: columns[key] for key in TEXT_COLUMNS})
    out.update({group: table["groups"].get(group, {}) for group in GROUPS})
    return out
