"""A task's summary row: its status, how it is made, and how a result file carries it.

A row is a plain dict (it is stored as JSON in the task's result file and read back on
resume): ``index``, ``file``, ``spec``, ``task``, ``status`` (a :class:`Status`),
``message``, ``inputs`` (the swept values), ``metrics``, ``cost``, ``verdicts``, ``events``
(name -> number: for a spec with `events`, ``count`` and the count of each kind) and
``input_hash``; a worker adds ``retryable`` (resume computes it again),
``unpublished`` (no file was published) and ``not_run`` (its result could not be written:
not a result at all).
"""

from __future__ import annotations

import enum
import json
from pathlib import Path

from cdyn.engine.batch.tasks import Task
from cdyn.engine.io.hdf5 import COMPLETE_ATTR
from cdyn.engine.io.records import read_root_attrs


class Status(enum.StrEnum):
    """How a task ended (a str: rows stay plain JSON, and compare equal to the text)."""

    OK = "ok"
    FAILED = "failed"
    #: A signal stopped the task: not a result (no row in the summary).
    INTERRUPTED = "interrupted"


#: Root attributes of a published task file: the task's input hash, its row (JSON), and
#: whether resume computes it again (a wall-time budget stop).
HASH_ATTR = "sweep_input_hash"
ROW_ATTR = "sweep_row"
RETRYABLE_ATTR = "sweep_retryable"


def new_row(task: Task, status: Status, message: str, with_file: bool = True) -> dict:
    """The row of ``task`` with no metrics yet (``file`` empty in a summary-only sweep,
    which writes no task file)."""
    return {"index": task.index, "file": task.file_name if with_file else "",
            "spec": task.spec_name,
            "task": task.kind, "status": status, "message": message,
            "inputs": task.inputs(), "metrics": {}, "cost": {}, "verdicts": {}, "events": {},
            "input_hash": task.input_hash}


def place(task: Task, file: str | None = None) -> dict:
    """Where a row read back belongs in this sweep (it may have been computed at another
    index of an earlier sweep of the same folder): its index, and its file (``file``: the
    one it was read from, "" for a row of the journal; default the task's own name)."""
    return {"index": task.index, "file": task.file_name if file is None else file}


def row_attrs(task: Task, row: dict) -> dict:
    """The root attributes that publish ``row`` in the task's result file."""
    return {HASH_ATTR: task.input_hash, ROW_ATTR: json.dumps(row, sort_keys=True),
            RETRYABLE_ATTR: bool(row.get("retryable"))}


def read_result_row(path: Path) -> tuple[str, dict] | None:
    """(input hash, row) stored in a task's result file, or None when the file is missing,
    unreadable, incomplete or not a sweep result."""
    attrs = read_root_attrs(path, (HASH_ATTR, ROW_ATTR, COMPLETE_ATTR))
    if attrs is None or HASH_ATTR not in attrs or ROW_ATTR not in attrs:
        return None
    # Files of older cdyn versions have no complete flag: their atomic rename suffices.
    if not bool(attrs.get(COMPLETE_ATTR, True)):
        return None
    try:
        return str(attrs[HASH_ATTR]), json.loads(attrs[ROW_ATTR])
    except (TypeError, ValueError):
        return None


def format_inputs(inputs: dict) -> str:
    """A row's swept inputs in one line."""
    return ", ".join(f"{k}={v:.6g}" for k, v in inputs.items()) or "(no swept inputs)"
