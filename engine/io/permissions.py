"""The mode of a file cdyn publishes: what the user's umask allows, as for any tool.

Every atomic writer creates its temporary with :func:`tempfile.mkstemp`, which makes it
0600 whatever the umask, and ``os.replace`` keeps that mode: without this step a result
shared in a group folder would be unreadable to the group. The final mode is
``0o666 & ~umask`` (what ``open(path, "w")`` would have given), set on the temporary
before the rename, so the published name never has another mode, not even briefly.
"""

from __future__ import annotations

import os
import threading

#: The mode open(2) asks for when it creates a regular file; the umask takes bits away.
CREATE_MODE = 0o666
#: Linux reports the process's umask here (kernel >= 4.7) without changing it.
_PROC_STATUS = "/proc/self/status"
_umask_lock = threading.Lock()


def current_umask() -> int:
    """The process's file-creation mask.

    Read from ``/proc/self/status`` where the kernel reports it; elsewhere by setting and
    restoring it under a lock (``os.umask`` has no read-only form, and a file another
    thread created in between would get the temporary mask, so the mask set meanwhile is
    the most restrictive one, 0o077, never 0).
    """
    try:
        with open(_PROC_STATUS, encoding="ascii") as handle:
            for line in handle:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _umask_lock:
        mask = os.umask(0o077)
        os.umask(mask)
    return mask


def publish_mode() -> int:
    """The mode a newly published file gets: ``0o666 & ~umask``."""
    return CREATE_MODE & ~current_umask()


def set_publish_mode(target) -> None:
    """Give ``target`` (a path, or an open file descriptor) the mode of a newly created
    file (:func:`publish_mode`); called on a temporary before it is renamed into place.

    Raises
    ------
    OSError
        The mode cannot be set (not the owner, read-only file system).
    """
    if isinstance(target, int):
        os.fchmod(target, publish_mode())
    else:
        os.chmod(target, publish_mode())
