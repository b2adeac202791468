"""The sweep folder: one driver at a time (a lock), staging files left by killed workers,
and results computed at another index moved onto their task's name."""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from cdyn.engine.batch.rows import read_result_row
from cdyn.engine.batch.tasks import Task
from cdyn.engine.errors import UsageError
from cdyn.engine.io.hdf5 import TMP_PREFIX
from cdyn.engine.io.publish import fsync_dir


@contextlib.contextmanager
def folder_lock(folder: Path) -> Iterator[None]:
    """An exclusive lock on the sweep folder: one driver per folder, so the driver may
    remove staging files (no other live writer can own them).

    Raises
    ------
    UsageError
        Another sweep holds the lock.
    """
    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UsageError(f"{folder}: another cdyn sweep is writing this folder") from None
        yield
    finally:
        os.close(fd)


def remove_temporaries(folder: Path) -> list[Path]:
    """Remove every staging/temporary file (``.cdyn-tmp-*``) in ``folder``."""
    removed = []
    for path in Path(folder).glob(f"{TMP_PREFIX}*"):
        with contextlib.suppress(OSError):
            path.unlink()
            removed.append(path)
    return removed


def adopt_moved_results(folder: Path, tasks: list[Task]) -> int:
    """Rename results computed at another index (a grid point added in front, a sample
    count changed) onto the name of the task with the same input hash, so that resume
    finds them by hash, not by position. A file that is some task's own name is never
    moved; each file is moved at most once.

    Returns
    -------
    int
        Number of files renamed.
    """
    present = {name for name in os.listdir(folder) if name.endswith(".h5")
               and not name.startswith(TMP_PREFIX)}
    names = {t.file_name for t in tasks}
    others = present - names
    if not others:  # every file is some task's own (or there is none: summary-only)
        return 0
    wanted = {}
    for task in tasks:
        if task.file_name not in present:
            wanted.setdefault((task.label, task.input_hash[:10]), task)
    if not wanted:
        return 0
    moved = 0
    for path in sorted(folder / name for name in others):
        # The name is LABEL-INDEX-HASH.h5 (Task.file_name); the label may hold dashes.
        head, _, digest = path.stem.rpartition("-")
        label, _, index = head.rpartition("-")
        task = wanted.get((label, digest))
        if task is None or not index.isdigit():
            continue
        found = read_result_row(path)
        if found is None or found[0] != task.input_hash:
            continue
        with contextlib.suppress(OSError):
            os.replace(path, folder / task.file_name)
            moved += 1
            del wanted[(label, digest)]
    if moved:
        fsync_dir(folder)
    return moved
