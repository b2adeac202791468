"""The symbolic solve run as a separate interpreter (``python -m``), for processes that may
not fork children of their own.

Dask's workers are daemonic processes, and :mod:`multiprocessing` refuses to start a
child from one; :func:`subprocess.run` has no such rule. The parent writes the pickled
(systems of equations, unknowns) to stdin and reads the pickled ("ok", solutions) or ("error",
message) from stdout; it kills the child at its time limit. A watchdog thread ends the
child on its own when the time limit has passed or its parent has died (so no orphan keeps
solving after a killed worker).
"""

from __future__ import annotations

import os
import pickle
import sys
import threading
import time

#: How often the watchdog looks at the clock and the parent (s).
WATCH_INTERVAL = 0.5
#: Extra time the watchdog gives beyond the parent's limit before it ends the child (s).
GRACE = 5.0


def _watchdog(deadline: float, parent: int) -> None:
    while True:
        time.sleep(WATCH_INTERVAL)
        if time.monotonic() > deadline or os.getppid() != parent:
            os._exit(3)


def main() -> None:
    timeout = float(sys.argv[1])
    threading.Thread(target=_watchdog, args=(time.monotonic() + timeout + GRACE,
                                             os.getppid()), daemon=True).start()
    from cdyn.engine.analysis.factor_split import solve_all

    systems, q = pickle.load(sys.stdin.buffer)
    try:
        result = ("ok", solve_all(systems, q))
    except Exception as exc:  # sympy raises NotImplementedError and others
        result = ("error", f"{type(exc).__name__}: {exc}")
    sys.stdout.buffer.write(pickle.dumps(result))
    sys.stdout.buffer.flush()


if __name__ == "__main__":
    main()
