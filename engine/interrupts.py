"""Signals and interrupts: the only module that installs signal handlers.

cdyn answers SIGINT (Ctrl-C) and SIGTERM (make, xargs, Slurm, a sweep driver stopping its
workers) the same way everywhere: the signal becomes one exception, :class:`Interrupted`,
which carries the signal's name and the exit code a shell expects (128 + the signal
number: 130, 143). Python's default SIGTERM action skips ``finally`` blocks, so without a
handler a scheduler's SIGTERM would leave staging files and lose partial results.

The context managers here are the only ways the engine changes a signal disposition:

- :func:`raising` while work runs that an interrupt should stop (an integration, a sweep
  driver's loop): the signal raises :class:`Interrupted` in the main thread;
- :func:`ignored` while something must not be cut short (the summary of a sweep, starting
  worker processes that inherit the disposition);
- :func:`deferred` while a signal must wait until a block is over (an executor's start-up);
- :func:`worker_handlers` in a worker process: SIGINT ignored, SIGTERM to a callback.

May import: nothing of cdyn but :mod:`cdyn.engine.errors`.
"""

from __future__ import annotations

import contextlib
import signal
import sys
from collections.abc import Callable, Iterator

from cdyn.engine.errors import EXIT_SIGINT, EXIT_SIGTERM

#: Exit code of each signal cdyn handles (the shell's 128 + signal number).
SIGNAL_EXIT_CODES = {"SIGINT": EXIT_SIGINT, "SIGTERM": EXIT_SIGTERM}
_SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM}


class Interrupted(BaseException):
    """SIGINT or SIGTERM stopped the work.

    A BaseException, like KeyboardInterrupt: no ``except Exception`` on the way (a
    solver's error handler, a ``suppress(Exception)`` around cleanup, an executor's handler
    of a task's own error) may turn the signal into an ordinary failure.

    Attributes
    ----------
    signal_name : str
        ``"SIGINT"`` or ``"SIGTERM"``.
    exit_code : int
        130 or 143.
    stage : str or None
        What was running, when the catcher knows it (``"setup"``, ``"the write"``).
    """

    def __init__(self, signal_name: str = "SIGINT", stage: str | None = None):
        super().__init__(signal_name)
        self.signal_name = signal_name
        self.exit_code = SIGNAL_EXIT_CODES[signal_name]
        self.stage = stage

    def at(self, stage: str) -> Interrupted:
        """The same interrupt, told what was running."""
        return Interrupted(self.signal_name, stage)

    def lines(self) -> list[str]:
        """The lines the CLI prints for it."""
        if self.stage is None:
            return [f"interrupted by {self.signal_name}"]
        return [f"interrupted by {self.signal_name} during {self.stage}; no result written "
                "(an earlier result under that name is kept)"]


def as_interrupted(exc: BaseException) -> Interrupted:
    """An :class:`Interrupted` for ``exc`` (itself, or SIGINT for a KeyboardInterrupt)."""
    return exc if isinstance(exc, Interrupted) else Interrupted("SIGINT")


#: Signals whose Interrupted was raised but not handled yet. A handler that fires while a
#: weakref callback or ``__del__`` runs (h5py's object cleanup) has its exception ignored by
#: Python, and the signal would be lost: a SIGTERM during the write of a result went
#: unanswered for the write's whole duration. :func:`raise_pending` raises it at the next
#: safe point; a catcher that handles the interrupt calls :func:`clear_pending`.
_PENDING: list[str] = []


def raise_pending() -> None:
    """Raise Interrupted for a signal whose exception was swallowed, if there is one."""
    if _PENDING:
        name = _PENDING[-1]
        _PENDING.clear()
        raise Interrupted(name)


def clear_pending() -> None:
    """Forget swallowed signals (the caller has handled the interrupt)."""
    _PENDING.clear()


def _install(handlers: dict[int, object]) -> dict[int, object]:
    """Install handlers; return the previous ones (none outside the main thread, where
    Python refuses: the main thread's handlers then stay in force)."""
    previous = {}
    try:
        for sig, handler in handlers.items():
            # recorded before the install: a signal just after it must find it recorded
            previous[sig] = signal.getsignal(sig)
            try:
                signal.signal(sig, handler)
            except ValueError:  # not the main thread
                del previous[sig]
                break
    except BaseException:
        # a signal between two installs ran a previous handler that raised (Interrupted):
        # put back the ones already replaced, or they would outlive the block never entered
        _restore(previous)
        raise
    return previous


def _restore(previous: dict[int, object]) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def _raiser(name: str) -> Callable:
    def handler(signum, frame):
        _PENDING.append(name)
        raise Interrupted(name)
    return handler


@contextlib.contextmanager
def raising(names: tuple[str, ...] = ("SIGINT", "SIGTERM")) -> Iterator[None]:
    """While inside, each signal in ``names`` raises :class:`Interrupted`.

    An Interrupted raised inside a weakref callback or ``__del__`` is ignored by Python and
    printed as "Exception ignored in ..."; it is kept for :func:`raise_pending`, so that
    printout would only break the one-line error: it is suppressed (other unraisable
    exceptions still reach the previous hook)."""
    previous_hook = sys.unraisablehook

    def hook(unraisable, previous=previous_hook):
        if not isinstance(unraisable.exc_value, (Interrupted, KeyboardInterrupt)):
            previous(unraisable)

    sys.unraisablehook = hook
    previous = _install({_SIGNALS[name]: _raiser(name) for name in names})
    try:
        yield
    finally:
        _restore(previous)
        sys.unraisablehook = previous_hook


@contextlib.contextmanager
def ignored(names: tuple[str, ...] = ("SIGINT", "SIGTERM")) -> Iterator[None]:
    """While inside, the signals in ``names`` are ignored (a second Ctrl-C must not lose
    the record of what finished; child processes started inside inherit SIG_IGN)."""
    previous = _install({_SIGNALS[name]: signal.SIG_IGN for name in names})
    try:
        yield
    finally:
        _restore(previous)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT/SIGTERM until the block is over, then raise them again to the handlers
    restored. Blocking them with pthread_sigmask would not do: a process pool's and Dask's
    threads do not block them, and Python runs the handler in the main thread whichever
    thread received the signal."""
    received: list[int] = []
    previous = _install({sig: (lambda signum, frame: received.append(signum))
                         for sig in _SIGNALS.values()})
    try:
        yield
    finally:
        _restore(previous)
        for sig in dict.fromkeys(received):
            if callable(previous.get(sig)) or previous.get(sig) == signal.SIG_DFL:
                signal.raise_signal(sig)


def worker_handlers(on_sigterm: Callable[[int, object], None]) -> None:
    """Dispositions of a worker process for its whole life: SIGINT ignored (a terminal's
    Ctrl-C reaches the whole process group; the driver alone decides what stops), SIGTERM
    to ``on_sigterm``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, on_sigterm)
