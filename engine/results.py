"""HDF5 result files (the only module that imports h5py).

Files are written atomically: a temporary file in the destination folder, flushed and
fsynced, then ``os.replace``-d onto the final name and the folder fsynced. An interrupted
or failed write never leaves a half-written file under the final name and never destroys
an earlier result; the final name is never opened for writing (h5py's open-'w' truncates a
file another process is reading).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import UsageError

TMP_PREFIX = ".cdyn-tmp-"


def _tmp_name(path: Path) -> str:
    # The writer's pid is part of the name, so a later write can tell a stray file left by a
    # killed writer (pid gone) from one another live process is writing.
    return f"{TMP_PREFIX}{path.name}.{os.getpid()}."


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stray_temporaries(path: Path) -> list[Path]:
    """Remove temporary files of earlier writers of ``path`` that were killed (kill -9)."""
    removed = []
    folder = path.parent if str(path.parent) else Path(".")
    prefix = f"{TMP_PREFIX}{path.name}."
    try:
        candidates = [p for p in folder.iterdir() if p.name.startswith(prefix)]
    except OSError:
        return removed
    for candidate in candidates:
        pid_text = candidate.name[len(prefix):].split(".", 1)[0]
        if pid_text.isdigit() and int(pid_text) != os.getpid() and not _pid_alive(int(pid_text)):
            with contextlib.suppress(OSError):
                candidate.unlink()
                removed.append(candidate)
    return removed


def write_atomic(path: Path, fill) -> None:
    """Create ``path`` by calling ``fill(h5file)`` on a temporary file, then renaming it.

    Raises
    ------
    UsageError
        When the folder cannot be created or written (read-only, disk full, ...).
    """
    import h5py

    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        clean_stray_temporaries(path)
        fd, tmp = tempfile.mkstemp(prefix=_tmp_name(path), suffix=".h5", dir=folder)
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
    os.close(fd)
    try:
        with h5py.File(tmp, "w", track_order=True) as f:
            fill(f)
            f.flush()
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        with contextlib.suppress(OSError):
            dir_fd = os.open(folder, os.O_RDONLY)
            try:
                os.fsync(dir_fd)
            finally:
                os.close(dir_fd)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def set_attrs(group, attrs: dict) -> None:
    """Store attributes, converting None to "" and dicts to JSON."""
    for key, value in attrs.items():
        if value is None:
            value = ""
        elif isinstance(value, dict):
            value = json.dumps(value, sort_keys=True)
        elif isinstance(value, bool):
            value = np.bool_(value)
        group.attrs[key] = value


def write_dataset(group, name: str, data, names: list[str] | None = None) -> None:
    ds = group.create_dataset(name, data=np.asarray(data, dtype=float))
    if names is not None:
        import h5py

        ds.attrs.create("names", list(names), dtype=h5py.string_dtype())
