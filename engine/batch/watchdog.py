"""Worker processes that exit when the process that started them dies.

A local pool's workers are children of a forkserver, itself a child of the driver. When
the driver is killed with SIGKILL (no handler runs, no pool shutdown), each worker waits
for its next task forever: it holds the write end of its own task queue, so it never sees
end of file, and the forkserver and multiprocessing's resource tracker stay alive as long
as a worker holds their pipes. :func:`watch_parent` starts a thread in the worker that
waits for the driver's exit (a pidfd, Linux >= 5.3; else polling the pid) and then stops
the worker the way the driver would: SIGTERM to itself (a running task unwinds through its
``finally`` blocks, removing its staging file), and SIGKILL after :data:`GRACE_S` if that
did not end it. With every worker gone the forkserver and the resource tracker see end of
file on their pipes and exit too.
"""

from __future__ import annotations

import os
import select
import signal
import threading
import time

#: Seconds between two checks of the driver when no pidfd is available.
POLL_S = 0.5
#: Seconds the worker gets to stop after its own SIGTERM.
GRACE_S = 2.0


def watch_parent(pid: int) -> threading.Thread | None:
    """Stop this process when process ``pid`` exits (see the module docstring).

    Returns
    -------
    threading.Thread or None
        The daemon thread that waits (None when ``pid`` is this process).
    """
    if pid == os.getpid():
        return None
    thread = threading.Thread(target=_wait_then_stop, args=(pid,), name="cdyn-watchdog",
                              daemon=True)
    thread.start()
    return thread


def _wait_then_stop(pid: int) -> None:
    _wait_for_exit(pid)
    # To the main thread: a signal taken by this thread would not interrupt the main
    # thread's blocking read of the task queue, so its handler would never run.
    signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)
    time.sleep(GRACE_S)
    os.kill(os.getpid(), signal.SIGKILL)


def _wait_for_exit(pid: int) -> None:
    """Return when process ``pid`` has exited (at once when it is already gone)."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return
    except (AttributeError, OSError):  # no pidfd_open (older kernel, not Linux)
        fd = None
    if fd is not None:
        try:
            select.select([fd], [], [])  # readable once the process has exited
        finally:
            os.close(fd)
        return
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        except PermissionError:  # alive, but another user's (the pid was reused)
            return
        time.sleep(POLL_S)


__all__ = ["GRACE_S", "watch_parent"]
