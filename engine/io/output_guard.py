"""What a command may write over: never one of its own inputs.

``cdyn run s.yaml -o s.yaml`` once replaced the spec with HDF5 and exited 0. Every command
that writes checks its outputs against its inputs here before any work is done: the same
file after resolving symbolic links (``os.path.samefile`` where both exist, else the
resolved paths), so that ``-o ./s.yaml``, ``-o link-to-s.yaml`` and a hard link are all
caught.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from cdyn.engine.errors import UsageError


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether ``a`` and ``b`` name the same file (links resolved; a missing file is
    compared by its resolved path)."""
    a, b = Path(a), Path(b)
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def refuse_folder_as_output(output: str | os.PathLike | None, flag: str) -> None:
    """Raise when ``output`` is an existing folder (``-o .`` failed only at the end of the
    run, as "Device or resource busy").

    Raises
    ------
    UsageError
        Names the flag and the folder.
    """
    if output is not None and Path(output).is_dir():
        raise UsageError(f"{flag}: {output} is a folder; give a file name (e.g. "
                         f"{Path(output) / 'result.h5'})")


def refuse_input_as_output(output: str | os.PathLike | None,
                           inputs: Iterable[str | os.PathLike | None], flag: str) -> None:
    """Raise when ``output`` is one of ``inputs``.

    Parameters
    ----------
    output : path or None
        The file the command would write (None: nothing to check).
    inputs : iterable of path or None
        The files the command reads (None entries and ``<...>`` pseudo-sources such as a
        spec given as text are skipped).
    flag : str
        The option that names ``output`` (``-o``, ``--plot``), for the message.

    Raises
    ------
    UsageError
        ``output`` is an input: it would be overwritten (nothing has been written).
    """
    if output is None:
        return
    for source in inputs:
        if source is None or str(source).startswith("<"):
            continue
        if same_file(output, source):
            raise UsageError(f"{flag}: {output} is an input of this command ({source}); "
                             "writing there would destroy it - choose another output")
