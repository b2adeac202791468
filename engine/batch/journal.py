"""The row journal of a summary-only sweep: ``DIR/summary-rows.jsonl``.

A summary-only sweep (``cdyn sweep --summary-only``) writes no file per task: its rows are
its results. The driver (alone, under the folder lock) appends each row to this journal as
it arrives, one JSON object a line, handing each line to the operating system at once (a
SIGKILL of the driver loses no row that arrived) and to the disk (fsync) every
:data:`SYNC_S` and at the end. ``summary.h5`` / ``summary.csv`` are still
written once, atomically, at the end (also after SIGINT/SIGTERM). A re-run resumes from the
journal: a row counts for the task with the same input hash, as a task file's does. A line
cut short by a kill is ignored.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

JOURNAL = "summary-rows.jsonl"
#: Seconds between two fsyncs of the journal.
SYNC_S = 5.0


def read_journal(folder: Path) -> dict[str, dict]:
    """The rows of the journal by input hash (the last row of a hash wins; lines that do
    not parse, such as one cut short by a kill, are skipped)."""
    rows: dict[str, dict] = {}
    try:
        with open(Path(folder) / JOURNAL, encoding="utf-8") as f:
            for line in f:
                try:
                    row = json.loads(line)
                except ValueError:
                    continue
                if isinstance(row, dict) and isinstance(row.get("input_hash"), str):
                    rows[row["input_hash"]] = row
    except (OSError, UnicodeDecodeError):
        return {}
    return rows


class Journal:
    """Appends rows to the journal of ``folder`` (see the module docstring).

    Parameters
    ----------
    folder : Path
    fresh : bool
        Start an empty journal (``--force``: every task is computed again).
    """

    def __init__(self, folder: Path, fresh: bool = False):
        self.path = Path(folder) / JOURNAL
        self._file = open(self.path, "w" if fresh else "a", encoding="utf-8")  # noqa: SIM115
        if not fresh and self._file.tell() and not self._ends_with_newline():
            self._file.write("\n")  # after a line cut short by a kill
        self._synced = time.monotonic()

    def _ends_with_newline(self) -> bool:
        with open(self.path, "rb") as f:
            f.seek(-1, os.SEEK_END)
            return f.read(1) == b"\n"

    def append(self, row: dict) -> None:
        self._file.write(json.dumps(row, sort_keys=True) + "\n")
        self._file.flush()
        now = time.monotonic()
        if now - self._synced >= SYNC_S:
            os.fsync(self._file.fileno())
            self._synced = now

    def close(self) -> None:
        """Flush and fsync the journal and close it."""
        if self._file.closed:
            return
        try:
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()


__all__ = ["JOURNAL", "SYNC_S", "Journal", "read_journal"]
