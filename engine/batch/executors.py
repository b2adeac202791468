"""Where sweep tasks run: local worker processes (default) or a Dask cluster.

Both executors have one small interface (:class:`Executor`): a context manager whose
:meth:`~Executor.imap_unordered` yields ``(position, result, error)`` as tasks finish, and
whose exit (normal or by an exception such as KeyboardInterrupt) cancels what has not run
and stops what is running. Dask is an optional dependency (``pip install 'cdyn[dask]'``)
and is imported only here, and only when a Dask executor is created.

An executor knows nothing of sweeps: the function it runs and the initialiser of its
worker processes are given to it (:func:`make_executor`, the constructors). Items travel
in chunks (``chunksize``): one submission, one pickle (objects the items share, such as a
spec's text, are pickled once per chunk) and one result message per chunk instead of per
item, which is what the inter-process round trip costs when an item takes milliseconds.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import os
import re
import select
import signal
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator

from cdyn.engine.errors import UsageError
from cdyn.engine.interrupts import deferred, ignored

DASK_HINT = "pip install 'cdyn[dask]'"
#: Seconds a worker gets to stop after SIGTERM before SIGKILL (see LocalPoolExecutor.close).
STOP_GRACE_S = 1.0
_ADDRESS_RE = re.compile(r"^(tcp|tls|ucx|inproc|ws|wss)://[^\s/]+(:\d+)?/?$|^[\w.-]+:\d+$")


class WorkerLost(Exception):
    """A task did not run to the end because its worker process died (or the pool broke);
    the task itself did not fail, and a re-run computes it."""


#: How many items go into the next chunk: an int, or a callable of the number of items
#: not yet submitted (the driver sizes chunks from the task times it has seen).
ChunkSize = int | Callable[[int], int]


def run_chunk(fn: Callable, chunk: list, *args, finish: Callable | None = None
              ) -> list[tuple]:
    """``[(result, error), ...]`` of ``fn(item, *args)`` for each item of ``chunk``, in
    order: an item's exception is its ``error`` and the others go on (as one item per
    submission would). ``finish(results, *args)``, when given, ends the chunk in the
    worker (it may write what the chunk's items kept) and returns the results sent back;
    an exception of it is every item's error."""
    out = []
    for item in chunk:
        try:
            out.append((fn(item, *args), None))
        except Exception as exc:
            out.append((None, exc))
    if finish is not None:
        try:
            out = finish(out, *args)
        except Exception as exc:
            out = [(None, exc)] * len(out)
    return out


def _chunks(items: list, chunksize: ChunkSize) -> Iterator[list[tuple[int, object]]]:
    """``items`` with their positions, in order, cut into chunks of ``chunksize``."""
    position = 0
    while position < len(items):
        size = chunksize(len(items) - position) if callable(chunksize) else chunksize
        size = max(1, int(size))
        yield list(enumerate(items[position:position + size], start=position))
        position += size


# --- local workers that exit with the driver -------------------------------------------
# A local pool's workers are children of a forkserver, itself a child of the driver. When
# the driver is killed with SIGKILL (no handler runs, no pool shutdown), each worker would
# wait for its next task forever: it holds the write end of its own task queue, so it
# never sees end of file, and the forkserver and multiprocessing's resource tracker stay
# alive as long as a worker holds their pipes. watch_parent starts a thread in the worker
# that waits for the driver's exit (a pidfd, Linux >= 5.3; else polling the pid) and then
# stops the worker the way the driver would: SIGTERM (a running task unwinds through its
# `finally` blocks, removing its staging file), and SIGKILL after WATCH_GRACE_S if that did
# not end it. With every worker gone the forkserver and the resource tracker see end of
# file on their pipes and exit too.

#: Seconds between two checks of the driver when no pidfd is available.
WATCH_POLL_S = 0.5
#: Seconds the worker gets to stop after its own SIGTERM.
WATCH_GRACE_S = 2.0


def watch_parent(pid: int) -> threading.Thread | None:
    """Stop this process when process ``pid`` exits (see the comment above).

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
    time.sleep(WATCH_GRACE_S)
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
        time.sleep(WATCH_POLL_S)


def _import(module: str) -> None:
    """Import ``module`` (in a Dask worker, before its first task)."""
    importlib.import_module(module)


def start_worker(parent: int, initializer: Callable[[], None] | None) -> None:
    """Initialiser of a local pool's workers: run ``initializer``, then exit when process
    ``parent`` (the driver) dies, even by SIGKILL (:func:`watch_parent`)."""
    if initializer is not None:
        initializer()
    watch_parent(parent)


class Executor(ABC):
    """Runs ``fn(item, *args)`` for many items; results arrive as they finish.

    Attributes
    ----------
    workers : int
        Number of worker processes (as requested or as found on the cluster).
    local : bool
        True when every worker is a process of this machine that is gone after
        :meth:`close`; the driver may then remove staging files they left.
    """

    workers: int = 1
    local: bool = True

    def __enter__(self) -> Executor:
        self.start()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        # A second Ctrl-C / SIGTERM while the workers are being stopped must not skip the
        # SIGKILL of a stuck worker or the pool's shutdown: the signals are held until
        # cancel() and close() are done, then delivered (the driver then reports the
        # interrupt).
        with deferred():
            try:
                if exc_type is not None:
                    self.cancel()
            finally:
                self.close()
        return False

    @abstractmethod
    def start(self) -> None:
        """Start the workers (or connect)."""

    @abstractmethod
    def imap_unordered(self, fn: Callable, items: list, *args, chunksize: ChunkSize = 1,
                       finish: Callable | None = None) -> Iterator[tuple]:
        """Yield ``(position, result, error)`` for each item as its chunk finishes.

        ``error`` is the exception ``fn`` raised (``result`` is then None); the executor
        goes on with the other items. ``chunksize`` items go to a worker at a time;
        ``finish`` ends each chunk in its worker (see :func:`run_chunk`)."""

    @abstractmethod
    def cancel(self) -> None:
        """Drop the items not started and stop the running ones as soon as possible."""

    @abstractmethod
    def close(self) -> None:
        """Release the workers (waits for them to exit)."""

    @abstractmethod
    def describe(self) -> str:
        """One line: what runs the tasks."""


class LocalPoolExecutor(Executor):
    """A :class:`concurrent.futures.ProcessPoolExecutor` of ``workers`` processes.

    Workers are started by a forkserver, never by a plain fork of the driver: a fork copies
    the driver's threads' locks (numpy/OpenBLAS, h5py, a loaded compiled model) in whatever
    state they are, and Python 3.12+ warns about forking a threaded process. The
    forkserver preloads the initialiser's module (and what it imports: cdyn's engine)
    once, so each worker starts without re-importing sympy and scipy.

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: the number of CPUs).
    initializer : callable, optional
        Called once in each worker process as it starts (the sweep's signal dispositions:
        :func:`cdyn.engine.batch.worker.worker_init`); picklable by reference.
    """

    def __init__(self, workers: int | None = None, initializer: Callable[[], None] | None = None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.local = True
        self.initializer = initializer
        self._pool = None
        self._futures: list = []
        self._stopping: list = []
        self._cancelled = False
        #: Times the pool broke (a worker died) and was started again.
        self.rebuilds = 0

    def start(self) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("forkserver")
        if self.initializer is not None:
            ctx.set_forkserver_preload([self.initializer.__module__])
        self._cancelled = False
        # The workers watch this process: killed with SIGKILL, it leaves no worker (and so
        # no forkserver) behind.
        self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                         initializer=start_worker,
                                         initargs=(os.getpid(), self.initializer))

    def imap_unordered(self, fn, items, *args, chunksize: ChunkSize = 1, finish=None):
        """See :meth:`Executor.imap_unordered`.

        At most ``workers`` chunks are submitted at a time, so every unfinished submitted
        chunk is running on a worker. When a worker dies (OOM killer, SIGKILL) the pool
        breaks: the items of the chunks it was running are lost (``WorkerLost``: not run,
        a re-run computes them), the pool is started again and the items not yet
        submitted go on (one dead worker does not lose the whole queue)."""
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        chunks = _chunks(items, chunksize)
        retry: list = []  # a chunk whose submission found the pool broken
        running: dict = {}
        while True:
            while len(running) < self.workers:
                chunk = retry.pop() if retry else next(chunks, None)
                if chunk is None:
                    break
                try:
                    future = self._pool.submit(run_chunk, fn, [i for _, i in chunk], *args,
                                               finish=finish)
                except BrokenProcessPool:
                    retry.append(chunk)
                    break
                running[future] = chunk
            if not running and not retry:
                return
            self._futures = list(running)
            done = wait(running, return_when=FIRST_COMPLETED)[0] if running else set()
            broken = False
            for future in done:
                chunk = running.pop(future)
                error = future.exception()
                if isinstance(error, BrokenProcessPool):
                    broken = True
                    error = WorkerLost(f"a worker process died ({error})")
                if error is not None:
                    for position, _ in chunk:
                        yield position, None, error
                    continue
                for (position, _), (result, item_error) in zip(chunk, future.result(),
                                                               strict=True):
                    yield position, result, item_error
            if broken or (not running and retry and self._is_broken()):
                # The chunks running on the broken pool all fail with BrokenProcessPool.
                for future in list(running):
                    for position, _ in running.pop(future):
                        yield position, None, WorkerLost("a worker process died (the pool "
                                                         "broke while this task ran)")
                if self._cancelled:
                    retry.clear()
                    chunks = iter(())
                    continue
                self._restart()

    def _is_broken(self) -> bool:
        return bool(getattr(self._pool, "_broken", False))

    def _restart(self) -> None:
        """Replace the broken pool by a new one (its processes are gone already)."""
        with contextlib.suppress(Exception):
            self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None
        self.rebuilds += 1
        self.start()

    def cancel(self) -> None:
        # ProcessPoolExecutor cannot stop a running call; SIGTERM does: each worker unwinds
        # its task through `finally` (removing its staging file) and exits, so the pool
        # breaks and the pending futures fail with BrokenProcessPool instead of running.
        # The futures are not cancelled here: Python 3.11's pool raises InvalidStateError
        # in its manager thread when a cancelled future's pool breaks.
        self._cancelled = True
        self._stopping = list((getattr(self._pool, "_processes", None) or {}).values())
        for process in self._stopping:
            with contextlib.suppress(OSError, AttributeError):
                process.terminate()

    def close(self) -> None:
        if self._pool is None:
            return
        # A terminated worker inside an integration still writes the partial result of
        # `cdyn run` before it returns (and that result is thrown away): give it
        # STOP_GRACE_S, then SIGKILL. A killed worker's staging file is removed by the
        # driver, and no final result is ever half-written (atomic rename).
        deadline = time.monotonic() + STOP_GRACE_S
        try:
            for process in self._stopping:
                try:
                    with contextlib.suppress(OSError, AttributeError, ValueError):
                        process.join(max(0.0, deadline - time.monotonic()))
                finally:  # whatever interrupted the wait, the worker is killed
                    with contextlib.suppress(OSError, AttributeError, ValueError):
                        if process.is_alive():
                            process.kill()
        finally:
            try:
                self._pool.shutdown(wait=True, cancel_futures=not self._stopping)
            finally:
                self._pool = None
                self._stopping = []

    def describe(self) -> str:
        return f"local pool, {self.workers} worker process{'es' if self.workers > 1 else ''}"


class DaskExecutor(Executor):
    """Tasks on a Dask cluster: an existing scheduler (``tcp://host:8786``) or a
    :class:`dask.distributed.LocalCluster` of ``workers`` processes (``local``).

    On a remote cluster the workers must have cdyn installed and see the sweep folder
    (a shared file system) and, to reuse compiled models, a shared ``$CDYN_CACHE_DIR``.
    A running Dask task cannot be stopped; on cancel the remote ones finish (atomically)
    on their own.

    ``preload`` names a module every worker starts importing as soon as the client is
    connected (the sweep's worker module: sympy, scipy and cdyn's engine), while the
    driver prepares the sweep, instead of on each worker's first task.
    """

    def __init__(self, address: str, workers: int | None = None, timeout: float = 10.0,
                 preload: str | None = None):
        address = address.strip()
        if address != "local" and not _ADDRESS_RE.match(address):
            raise UsageError(f"--scheduler: expected 'local' or a scheduler address such as "
                             f"tcp://host:8786, got '{address}'")
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise UsageError(f"--scheduler needs Dask, which is not installed: "
                             f"{DASK_HINT}") from None
        self.address = address
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.local = address == "local"
        self.timeout = timeout
        self.preload = preload
        self._preloading: list = []
        self._cluster = None
        self._client = None
        self._futures: list = []

    def start(self) -> None:
        import distributed

        try:
            if self.local:
                # The worker processes inherit an ignored SIGINT (it survives exec), so a
                # terminal's Ctrl-C, which reaches the whole process group, stops only the
                # driver; the driver then cancels and closes the cluster.
                with ignored(("SIGINT",)):
                    self._cluster = distributed.LocalCluster(
                        n_workers=self.workers, threads_per_worker=1, processes=True,
                        dashboard_address=None, silence_logs=logging.ERROR)
                self._client = distributed.Client(self._cluster, timeout=self.timeout)
            else:
                self._client = distributed.Client(self.address, timeout=self.timeout)
                self.workers = max(1, len(self._client.scheduler_info().get("workers", {})))
        except OSError as exc:
            self.close()
            raise UsageError(f"--scheduler {self.address}: cannot connect: {exc}") from None
        if self.preload:
            with contextlib.suppress(Exception):  # only saves time; a task imports it too
                # One task per worker (kept: a released future would be cancelled).
                self._preloading = [
                    self._client.submit(_import, self.preload, workers=[address],
                                        pure=False)
                    for address in self._client.scheduler_info().get("workers", {})]

    def imap_unordered(self, fn, items, *args, chunksize: ChunkSize = 1, finish=None):
        """See :meth:`Executor.imap_unordered`. Two chunks per worker are in flight (the
        next one is cut, and ``chunksize`` asked, when one finishes), so a worker never
        waits for the driver and chunk sizes can follow the task times."""
        import distributed

        chunks = _chunks(items, chunksize)
        futures: dict = {}
        pending = distributed.as_completed()

        def submit() -> None:
            chunk = next(chunks, None)
            if chunk is not None:
                # pure=False: a re-run must execute again (the results decide what is done).
                future = self._client.submit(run_chunk, fn, [i for _, i in chunk], *args,
                                             finish=finish, pure=False)
                futures[future] = chunk
                pending.add(future)

        for _ in range(2 * self.workers):
            submit()
        self._futures = list(futures)
        for future in pending:
            chunk = futures.pop(future)
            submit()
            self._futures = list(futures)
            try:
                results = future.result()
            except distributed.KilledWorker as exc:
                results = [(None, WorkerLost(f"Dask worker died ({exc})"))] * len(chunk)
            except Exception as exc:  # raised by Dask itself (run_chunk keeps the tasks')
                results = [(None, exc)] * len(chunk)
            for (position, _), (result, error) in zip(chunk, results, strict=True):
                yield position, result, error

    def cancel(self) -> None:
        # The scheduler logs the cancelled keys' lost results as errors; after a cancel
        # they are expected, and the driver reports what finished.
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        if self._client is not None and self._futures:
            with contextlib.suppress(Exception):
                self._client.cancel(self._futures, force=True)

    def close(self) -> None:
        # Closing the LocalCluster stops its worker processes (so no local writer is left
        # when the driver removes staging files).
        for thing in (self._client, self._cluster):
            if thing is not None:
                with contextlib.suppress(Exception):
                    thing.close()
        self._client = self._cluster = None

    def describe(self) -> str:
        where = "Dask LocalCluster" if self.local else f"Dask scheduler {self.address}"
        return f"{where}, {self.workers} worker process{'es' if self.workers > 1 else ''}"


def make_executor(workers: int | None = None, scheduler: str | None = None,
                  initializer: Callable[[], None] | None = None) -> Executor:
    """The executor of ``cdyn sweep``: a local pool, or Dask when ``scheduler`` is given.

    ``initializer`` runs in each local worker process as it starts (Dask workers are not
    started by cdyn: a LocalCluster's inherit an ignored SIGINT instead; they import the
    initialiser's module as soon as they are connected).

    Raises
    ------
    UsageError
        Bad ``--workers`` or ``--scheduler``, or Dask missing for ``--scheduler``.
    """
    if workers is not None and workers < 1:
        raise UsageError(f"--workers: must be at least 1, got {workers}")
    if scheduler is not None:
        return DaskExecutor(scheduler, workers, preload=getattr(initializer, "__module__",
                                                                None))
    return LocalPoolExecutor(workers, initializer)


__all__ = ["DASK_HINT", "DaskExecutor", "Executor", "LocalPoolExecutor", "WorkerLost",
           "make_executor"]
