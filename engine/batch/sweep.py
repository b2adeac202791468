"""`cdyn sweep` and `cdyn batch`: many runs (or equilibria analyses) of specs, one file each.

A sweep is a list of :class:`Task` objects built from a :class:`SweepPlan`: the Cartesian
product of the grid axes (parameters or initial values, ``NAME=START:STOP:NUM`` or a comma
list), times ``samples`` draws of the random variables (``NAME=uniform(a,b)``,
``normal(mu,sigma)``, ``loguniform(a,b)``; one :class:`numpy.random.Generator` seeded with
``seed``, the same draws at every grid point). Nothing in the syntax is evaluated: each form
is matched by a regular expression and its numbers are read with :func:`float`.

Each task writes its own HDF5 result under the sweep folder, named
``task-<index>-<hash>.h5`` from its index and :attr:`Task.input_hash` (a SHA-256 of
everything the result depends on). The worker writes a staging file (through the atomic
writers of :mod:`.results` and :mod:`.run`), adds the input hash and its summary row to the
root attributes, fsyncs and renames it onto the final name: a result is complete or absent,
never half-written, and two workers never write one file. Re-running the same sweep skips
every task whose file carries the same input hash (``force=True`` recomputes). Only the
driver (:func:`run_sweep`) writes ``summary.h5`` and ``summary.csv``: one row per finished
task with its inputs, status, message, drift metrics, cost and, for equilibria tasks, the
number of equilibrium sets by stability verdict.

The executors (local process pool, Dask) live in :mod:`.executors`; this module never
imports Dask.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import signal
import sys
import time
import uuid
from collections import Counter
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from cdyn.engine import __version__
from cdyn.engine.errors import CdynError, SpecError, UsageError
from cdyn.engine.io.hdf5 import TMP_PREFIX, write_text_atomic
from cdyn.engine.spec.sweep_syntax import (  # noqa: F401  (re-read by the CLI and tests)
    DISTRIBUTIONS,
    MAX_TASKS,
    TASK_KINDS,
    Distribution,
    Variable,
    parse_axis,
    parse_distribution,
    parse_variable,
    variable,
)

#: Root attribute that engine/results.py writes last into every file (absent in files of
#: older cdyn versions, which are complete by their atomic rename alone).
COMPLETE_ATTR = "complete"

FORMAT = "cdyn.sweep"
FORMAT_VERSION = 1
#: Format of the record a task writes when it fails before producing a result.
FAILURE_FORMAT = "cdyn.sweep-failure"
SUMMARY_H5 = "summary.h5"
SUMMARY_CSV = "summary.csv"
#: The seed of a Monte Carlo sweep, kept in its folder: an unseeded sweep re-run on the
#: same folder draws the same samples (so it resumes), issue #8.
SEED_FILE = "sweep-seed"
#: Verdicts of `cdyn equilibria` (engine/stability.py), counted per task.
VERDICTS = ("conditionally unstable", "conditionally stable",
            "conditionally asymptotically stable", "inconclusive")
STATUSES = ("ok", "failed", "interrupted")



@dataclass(frozen=True)
class SweepPlan:
    """What to sweep: grid axes (product), random variables (``samples`` draws), task kind.

    Attributes
    ----------
    grid : tuple of Variable
        Axes with values; the tasks are their Cartesian product (first axis slowest).
    random : tuple of Variable
        Random variables, drawn ``samples`` times (in name order, one Generator).
    samples : int
        Draws per grid point (1 without random variables).
    seed : int or None
    task : {'run', 'equilibria'}
    """

    grid: tuple[Variable, ...] = ()
    random: tuple[Variable, ...] = ()
    samples: int = 1
    seed: int | None = None
    task: str = "run"
    #: Where the seed came from: "--seed", "sweep.seed", "saved" (the folder's
    #: :data:`SEED_FILE`, from an earlier unseeded run) or "chosen" (new, at random).
    seed_origin: str = field(default="", compare=False)

    @property
    def size(self) -> int:
        return math.prod(len(v.values) for v in self.grid) * self.samples

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in (*self.grid, *self.random))

    def points(self) -> list[dict[str, tuple[float, bool]]]:
        """Every task's swept values, in task order: ``{name: (value, offset)}``."""
        draws: dict[str, np.ndarray] = {}
        if self.random:
            rng = np.random.default_rng(self.seed)
            for v in sorted(self.random, key=lambda v: v.name):
                draws[v.name] = v.distribution.sample(rng, self.samples)
        out = []
        for combo in itertools.product(*(v.values for v in self.grid)):
            base = {v.name: (float(x), v.offset) for v, x in zip(self.grid, combo, strict=True)}
            for k in range(self.samples):
                point = dict(base)
                for v in self.random:
                    point[v.name] = (float(draws[v.name][k]), v.offset)
                out.append(point)
        return out


def make_plan(spec, *, grid: list[str] | None = None, random: list[str] | None = None,
              initial: list[str] | None = None, samples: int | None = None,
              seed: int | None = None, task: str | None = None,
              saved_seed: int | None = None) -> SweepPlan:
    """Merge the command-line flags with the spec's ``sweep:`` section into a plan.

    A flag kind replaces the section's entries of that kind: any ``--grid`` replaces
    ``sweep.grid``, any ``--random`` ``sweep.random``, any ``--initial``
    ``sweep.initial``; ``--samples``, ``--seed`` and ``--task`` replace their keys.
    Without either seed, random variables use ``saved_seed`` (the sweep folder's, see
    :func:`saved_seed`), else a new seed chosen at random.

    Raises
    ------
    UsageError
        Bad flag syntax, unknown names, a random variable without ``--samples``...
    """
    section = getattr(spec, "sweep", None) or {}
    variables: list[Variable] = []
    if grid is not None:
        variables += [parse_variable(g, "--grid", random=False) for g in grid]
    else:
        variables += list(section.get("grid", ()))
    if random is not None:
        variables += [parse_variable(r, "--random", random=True) for r in random]
    else:
        variables += list(section.get("random", ()))
    if initial is not None:
        variables += [parse_variable(i, "--initial", random=None) for i in initial]
    else:
        variables += list(section.get("initial", ()))
    task = task if task is not None else section.get("task", "run")
    if task not in TASK_KINDS:
        raise UsageError(f"--task: expected one of {', '.join(TASK_KINDS)}, got '{task}'")
    samples = samples if samples is not None else section.get("samples")
    origin = "--seed" if seed is not None else "sweep.seed"
    seed = seed if seed is not None else section.get("seed")
    if seed is None and saved_seed is not None:
        seed, origin = saved_seed, "saved"
    seen = Counter(v.name for v in variables)
    if dup := [k for k, c in seen.items() if c > 1]:
        raise UsageError(f"sweep: '{dup[0]}' is swept twice (a flag replaces only the "
                         "spec's sweep: entries of its own kind: --grid, --random, --initial)")
    for v in variables:
        _check_name(spec, v, task)
    axes = tuple(v for v in variables if v.distribution is None)
    draws = tuple(v for v in variables if v.distribution is not None)
    if draws and samples is None:
        raise UsageError(f"--samples: random variables ({', '.join(v.name for v in draws)}) "
                         "need --samples N")
    if samples is not None and not draws:
        raise UsageError("--samples: there is no random variable to draw (--random or "
                         "--initial NAME=dist(a,b))")
    if samples is not None and not 1 <= samples <= MAX_TASKS:
        raise UsageError(f"--samples: must be between 1 and {MAX_TASKS}, got {samples}")
    if seed is not None and seed < 0:
        raise UsageError(f"--seed: must be >= 0, got {seed}")
    if draws and seed is None:
        # An unseeded Monte Carlo sweep could never be resumed or repeated: pick a seed and
        # record it (in the summary's attributes) instead of drawing from the OS each time.
        seed, origin = int(np.random.SeedSequence().entropy % 2**63), "chosen"
    if not variables:
        raise UsageError("sweep: nothing to sweep; give --grid NAME=START:STOP:NUM, --random "
                         "or --initial (or a sweep: section in the spec)")
    plan = SweepPlan(grid=axes, random=draws, samples=samples or 1, seed=seed, task=task,
                     seed_origin=origin if draws else "")
    if plan.size > MAX_TASKS:
        raise UsageError(f"sweep: {plan.size} tasks exceed the limit of {MAX_TASKS}")
    return plan


def saved_seed(folder: Path) -> int | None:
    """The seed kept in a sweep folder (:data:`SEED_FILE`), or None."""
    try:
        text = (Path(folder) / SEED_FILE).read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None


def save_seed(folder: Path, seed: int) -> None:
    """Keep ``seed`` in ``folder`` (atomically; the driver alone, under the folder lock)."""
    path = Path(folder) / SEED_FILE
    if saved_seed(folder) == seed:
        return
    write_text_atomic(path, f"{int(seed)}\n")


def _check_name(spec, v: Variable, task: str) -> None:
    import difflib

    if v.is_initial:
        if task != "run":
            raise UsageError(f"--initial {v.name}: initial data is swept only for --task run")
        group, coord = v.name.split(".", 1)
        if group == "q_dot" and coord.endswith("_dot"):
            coord = coord[: -len("_dot")]
        if coord not in spec.coordinates:
            raise UsageError(f"--initial {v.name}: no coordinate '{coord}' (coordinates: "
                             f"{', '.join(spec.coordinates)})")
        given = spec.initial.q if group == "q" else spec.initial.q_dot
        key = coord if group == "q" else coord + "_dot"
        if v.offset and key not in given:
            raise UsageError(f"--initial {v.name}: the spec gives no initial.{group} value "
                             f"for {coord} to perturb; give an absolute value (without '+')")
        return
    if v.name not in spec.parameters:
        hint = difflib.get_close_matches(v.name, list(spec.parameters), n=1)
        extra = f" (did you mean '{hint[0]}'?)" if hint else (
            f"; parameters are: {', '.join(spec.parameters)}" if spec.parameters
            else "; the spec has none")
        flag = "--random" if v.distribution is not None else "--grid"
        raise UsageError(f"{flag} {v.name}: no parameter named '{v.name}'{extra}")


# --- tasks --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Task:
    """One unit of work: a spec (as text), its overrides, what to compute.

    Plain data (picklable for worker processes and Dask); the spec is carried as text so a
    remote worker needs no access to the spec file.

    Attributes
    ----------
    index : int
        Position in the sweep (0-based).
    kind : {'run', 'equilibria'}
    spec_text, spec_source, spec_name : str
    parameters : dict of str to str
        ``--set`` overrides (values as text; swept floats as ``repr``, which round-trips).
    initial : dict of str to (float, bool)
        ``q.X`` / ``q_dot.X`` -> (value, offset).
    request : dict
        Fields of :class:`~cdyn.engine.run.simulate.RunRequest` (None = the spec's).
    label : str
        File-name stem prefix (``task`` for sweeps, the spec name for batches).
    """

    index: int
    kind: str
    spec_text: str
    spec_source: str
    spec_name: str
    parameters: dict = field(default_factory=dict)
    initial: dict = field(default_factory=dict)
    request: dict = field(default_factory=dict)
    label: str = "task"
    swept: tuple = ()

    @property
    def input_hash(self) -> str:
        """SHA-256 (hex) of everything the task's result depends on.

        The spec's ``sweep:`` section is left out, so that adding samples or grid points
        to it keeps the results already computed."""
        doc = {"format": f"{FORMAT}-task/{FORMAT_VERSION}", "cdyn": __version__,
               "kind": self.kind, "spec": _spec_digest(self.spec_text),
               "parameters": self.parameters,
               "initial": {k: [repr(float(v)), bool(o)] for k, (v, o) in self.initial.items()},
               "request": {k: v for k, v in self.request.items() if v is not None}}
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()

    @property
    def file_name(self) -> str:
        return f"{self.label}-{self.index:05d}-{self.input_hash[:10]}.h5"

    def inputs(self) -> dict:
        """The swept inputs of this task, ``{name: value}`` (for the summary)."""
        out = {k: float(v) for k, v in self.parameters.items() if k in self.swept}
        out.update({k: float(v) for k, (v, _) in self.initial.items()})
        return out

    def load(self):
        """The task's :class:`~cdyn.engine.spec.document.Spec` (overrides and initial values applied).

        Raises
        ------
        SpecError
            A parameter value that makes the spec invalid.
        """
        from cdyn.engine.spec.document import load_spec_text

        spec = load_spec_text(self.spec_text, self.spec_source, dict(self.parameters),
                              default_name=self.spec_name)
        return _with_initial(spec, self.initial) if self.initial else spec


def _with_initial(spec, initial: dict):
    """``spec`` with initial values replaced (or offset) by the task's, as exact rationals
    of the doubles (so float() gives back the same double)."""
    import sympy as sp

    q, q_dot = dict(spec.initial.q), dict(spec.initial.q_dot)
    for name, (value, offset) in initial.items():
        group, coord = name.split(".", 1)
        if group == "q_dot" and coord.endswith("_dot"):
            coord = coord[: -len("_dot")]
        target, key = (q, coord) if group == "q" else (q_dot, coord + "_dot")
        # make_plan checks the names against the spec; a Task built otherwise (the API, a
        # batch of other specs) is refused here with the same words, not a KeyError.
        if group not in ("q", "q_dot") or coord not in spec.coordinates:
            raise UsageError(f"--initial {name}: no coordinate '{coord}' (coordinates: "
                             f"{', '.join(spec.coordinates)})")
        if offset and key not in target:
            raise UsageError(f"--initial {name}: the spec gives no initial.{group} value "
                             f"for {coord} to perturb; give an absolute value (without '+')")
        x = float(value) + (float(target[key]) if offset else 0.0)
        target[key] = sp.Rational(x)
    return dataclasses.replace(spec, initial=dataclasses.replace(spec.initial, q=q,
                                                                 q_dot=q_dot))


def _without_sweep_section(text: str) -> str:
    """The spec text without its top-level ``sweep:`` block.

    The block's exact extent comes from the composed YAML (the ``sweep`` key's first line
    to the last line of its value), not from the look of the lines: a quoted top-level key
    after the block (``"simulate":``) is not part of it (issue #8). Whole lines are removed,
    so the text left is the same as a line-based cut of an ordinary spec gives. Text that
    does not compose to a mapping with a ``sweep`` key is returned as is."""
    import yaml

    from cdyn.engine.spec.yaml_source import _LOADER

    try:
        root = yaml.compose(text, Loader=_LOADER)
    except yaml.YAMLError:
        return text
    if not isinstance(root, yaml.MappingNode):
        return text
    for key, value in root.value:
        if isinstance(key, yaml.ScalarNode) and key.value == "sweep":
            first = key.start_mark.line
            end = value.end_mark.line + (1 if value.end_mark.column > 0 else 0)
            lines = text.splitlines(keepends=True)
            return "".join(lines[:first] + lines[max(end, first + 1):])
    return text


@lru_cache(maxsize=64)
def _spec_digest(text: str) -> str:
    """SHA-256 of the spec text without its ``sweep:`` section (cached: a sweep's tasks
    share one text, and the hash is asked for often)."""
    return hashlib.sha256(_without_sweep_section(text).encode()).hexdigest()


def make_tasks(spec, plan: SweepPlan, sets: dict[str, str] | None = None,
               request: dict | None = None) -> list[Task]:
    """The tasks of ``plan`` on ``spec`` (``sets``: fixed ``--set`` overrides of all)."""
    tasks = []
    swept = tuple(v.name for v in (*plan.grid, *plan.random) if not v.is_initial)
    for index, point in enumerate(plan.points()):
        parameters = dict(sets or {})
        initial = {}
        for name, (value, offset) in point.items():
            if "." in name:
                initial[name] = (value, offset)
            else:
                parameters[name] = repr(value)
        tasks.append(Task(index=index, kind=plan.task, spec_text=spec.text,
                          spec_source=spec.source, spec_name=spec.name,
                          parameters=parameters, initial=initial,
                          request=dict(request or {}), swept=swept))
    return tasks


def batch_tasks(specs: list, sets: dict[str, str] | None = None,
                request: dict | None = None, kind: str = "run") -> list[Task]:
    """One task per spec (``cdyn batch``); files are named after the specs."""
    return [Task(index=i, kind=kind, spec_text=s.text, spec_source=s.source,
                 spec_name=s.name, parameters=dict(sets or {}), request=dict(request or {}),
                 label=s.name) for i, s in enumerate(specs)]


# --- the worker ---------------------------------------------------------------------------
class WorkerTerminated(BaseException):
    """SIGTERM in a worker process while a task runs: unwind (removing the staging file)."""


_ACTIVE: dict = {"task": False, "pool_worker": False, "folder": None}


def _worker_sigterm(signum, frame):
    if _ACTIVE["task"]:
        raise WorkerTerminated()
    os._exit(143)  # idle: nothing to clean up


def _remove_own_temporaries() -> None:
    """Remove this process's staging/temporary files (their names carry its pid)."""
    if _ACTIVE["folder"] is not None:
        for path in Path(_ACTIVE["folder"]).glob(f"{TMP_PREFIX}*.{os.getpid()}.*"):
            with contextlib.suppress(OSError):
                path.unlink()


def _unraisable(hook_args) -> None:
    # SIGTERM raised inside a finalizer (a gc callback, e.g. h5py closing an object) is
    # swallowed by Python instead of unwinding the task: clean up and exit here instead.
    if isinstance(hook_args.exc_value, WorkerTerminated):
        _remove_own_temporaries()
        os._exit(143)
    sys.__unraisablehook__(hook_args)


def worker_init() -> None:
    """Initializer of local worker processes.

    SIGINT is ignored: a terminal's Ctrl-C reaches the whole process group, and the driver
    alone decides what stops (it terminates the workers with SIGTERM). SIGTERM unwinds a
    running task through its ``finally`` blocks (Python's default would skip them and leave
    the staging file)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_sigterm)
    sys.unraisablehook = _unraisable
    _ACTIVE["pool_worker"] = True


def execute_task(task: Task, folder: str) -> dict:
    """Run one task and publish its result file; return its summary row.

    Never raises for a task's own failure (bad parameter value, numerical failure): the row
    (and a small failure record under the result's name) says ``failed`` and why. An
    interrupted run (SIGINT/SIGTERM during integration) publishes nothing and returns
    status ``interrupted``. Two kinds of failure publish nothing either, so that a re-run
    computes the task again (issue #8): an unexpected exception (a bug: the row says
    ``internal error: TYPE: message``) and a result that cannot be written (disk full,
    file size limit, I/O error, permissions: the row carries ``not_run`` and the message
    names the task's final file). A run stopped by its wall-time budget is published with
    ``retryable`` set (the budget depends on the machine's load): resume recomputes it.

    Returns
    -------
    dict
        The summary row (see :func:`_row`).
    """
    started = time.perf_counter()
    final = Path(folder) / task.file_name
    # pid (for _remove_own_temporaries) and a random part: never the name of a staging
    # file another process (a reused pid, another host on a shared folder) still writes.
    stage = final.with_name(f"{TMP_PREFIX}{final.name}.{os.getpid()}."
                            f"{uuid.uuid4().hex[:12]}.stage.h5")
    row = _row(task, "failed", "")
    _ACTIVE["task"], _ACTIVE["folder"] = True, str(folder)
    stopped = False  # a signal stopped this worker: it exits after cleaning up
    try:
        try:
            spec = task.load()
            if task.kind == "run":
                _run_task(spec, task, stage, row)
            else:
                _equilibria_task(spec, stage, row)
        except CdynError as exc:
            stage.unlink(missing_ok=True)
            if exc.exit_code in (130, 143):  # the run engine's "interrupted outside the
                row["status"] = "interrupted"  # integration": not a result of this task
                stopped = True
                return row
            if _is_write_failure(exc, stage):
                return _not_written(row, str(exc), stage, final)
            row["status"] = "failed"
            row["message"] = "; ".join(exc.lines()) if isinstance(exc, SpecError) else str(exc)
        except Exception as exc:  # a bug, not a result of the task: retried by a re-run
            stage.unlink(missing_ok=True)
            row.update(status="failed", message=f"internal error: {type(exc).__name__}: "
                       f"{_one_line(exc)}", unpublished=True)
            return row
        if row["status"] == "interrupted":
            stopped = True
            return row
        row["cost"]["wall_s"] = time.perf_counter() - started
        if row["status"] == "failed" and _budget_stop(row["message"]):
            row["retryable"] = True
        try:
            if not stage.exists():
                _write_failure(stage, task, row)
            _publish(stage, final, {"sweep_input_hash": task.input_hash,
                                    "sweep_row": json.dumps(row, sort_keys=True),
                                    "sweep_retryable": bool(row.get("retryable"))})
        except UsageError as exc:
            return _not_written(row, str(exc), stage, final)
        except OSError as exc:
            return _not_written(row, f"cannot write {stage}: {exc.strerror or exc}", stage,
                                final)
        return row
    except BaseException:  # WorkerTerminated, KeyboardInterrupt, SystemExit
        stopped = True
        raise
    finally:
        _ACTIVE["task"] = False
        stage.unlink(missing_ok=True)
        if stopped and _ACTIVE["pool_worker"]:
            # A local worker that was told to stop (SIGTERM, or a signal that interrupted
            # the run) exits now rather than take the next task of a cancelled sweep.
            os._exit(143)


def _is_write_failure(exc: CdynError, stage: Path) -> bool:
    """Whether ``exc`` is the result writer's "cannot write STAGE: ..." (the environment:
    disk full, file size limit, I/O error, permissions), not a failure of the task."""
    return isinstance(exc, UsageError) and str(exc).startswith(f"cannot write {stage}")


def _not_written(row: dict, message: str, stage: Path, final: Path) -> dict:
    """The row of a task whose result could not be written: not a result (nothing is
    published, a re-run computes it), the message naming the task's final file."""
    message = message.replace(str(stage), str(final))
    message = message.replace(" (an earlier result under that name is kept)", "")
    row.update(status="failed", message=message, not_run=True, unpublished=True)
    return row


def _budget_stop(message: str) -> bool:
    """A run stopped by its wall-time budget (``simulate.max_wall_time``): how far it gets
    depends on the machine's load, so resume recomputes it."""
    return "exceeded simulate.max_wall_time" in message


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return _clip(text, 300) if text else "(no message)"


def _row(task: Task, status: str, message: str) -> dict:
    return {"index": task.index, "file": task.file_name, "spec": task.spec_name,
            "task": task.kind, "status": status, "message": message,
            "inputs": task.inputs(), "metrics": {}, "cost": {}, "verdicts": {},
            "input_hash": task.input_hash}


def _run_task(spec, task: Task, stage: Path, row: dict) -> None:
    from cdyn.engine.run.simulate import RunRequest, run

    result = run(spec, stage, RunRequest(**task.request), progress=False)
    if result.status == "interrupted":
        row["status"] = "interrupted"
        return
    s = result.summary
    solver = s["solver"]
    row.update(status=result.status, message=result.message)
    row["metrics"] = {k: float(v) for k, v in s["metrics"].items()}
    row["cost"] = {"n_steps": int(solver["n_steps"]), "nfev": int(solver["nfev"]),
                   "setup_s": float(solver["setup_s"]),
                   "integrate_s": float(solver["integrate_s"]),
                   "t_reached": float(solver["t_reached"])}
    row["backend"] = solver["backend"]


def _equilibria_task(spec, stage: Path, row: dict) -> None:
    from cdyn.engine.analysis.classify import analyze, write

    t0 = time.perf_counter()
    doc, notes = analyze(spec)
    write(doc, notes, stage, spec)
    counts = Counter(s["verdict"] for s in doc["sets"])
    row["verdicts"] = {v: int(counts.get(v, 0)) for v in VERDICTS}
    row["verdicts"]["sets"] = len(doc["sets"])
    row["cost"] = {"analysis_s": time.perf_counter() - t0}
    row.update(status="ok", message=f"{len(doc['sets'])} equilibrium set(s)")


def _write_failure(stage: Path, task: Task, row: dict) -> None:
    from cdyn.engine.io.hdf5 import set_attrs, write_atomic

    def fill(f):
        set_attrs(f, {"format": FAILURE_FORMAT, "format_version": FORMAT_VERSION,
                      "status": "failed", "message": row["message"], "cdyn_version": __version__,
                      "spec_name": task.spec_name, "spec_text": task.spec_text,
                      "spec_source": task.spec_source,
                      "parameters": json.dumps(task.parameters, sort_keys=True)})

    write_atomic(stage, fill)


def _publish(stage: Path, final: Path, attrs: dict) -> None:
    """Add ``attrs`` to the staging file (ours alone), fsync it, rename it onto ``final``.

    The final name is never opened for writing (pitfalls: h5py's open-'w' truncates a file
    a reader has open)."""
    import h5py

    with h5py.File(stage, "r+") as f:
        for key, value in attrs.items():
            f.attrs[key] = value
        f.flush()
    with open(stage, "rb+") as handle:
        os.fsync(handle.fileno())
    os.replace(stage, final)
    _fsync_dir(final.parent)


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def read_result_row(path: Path) -> tuple[str, dict] | None:
    """(input hash, row) stored in a task's result file, or None when the file is missing,
    unreadable or not a sweep result."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            digest = f.attrs.get("sweep_input_hash")
            row = f.attrs.get("sweep_row")
            if digest is None or row is None or not bool(f.attrs.get(COMPLETE_ATTR, True)):
                return None
            return _text(digest), json.loads(_text(row))
    except (OSError, ValueError, KeyError):
        return None


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


# --- the driver ---------------------------------------------------------------------------
class SweepInterrupted(BaseException):
    """SIGINT/SIGTERM in the driver (exit code 130/143).

    A BaseException, like KeyboardInterrupt: no ``except Exception`` on the way (an
    executor's handler of a task's own error, a ``suppress(Exception)`` around cleanup)
    may turn the signal into a failed task (issue #8)."""

    def __init__(self, name: str, code: int):
        super().__init__(name)
        self.name, self.code = name, code


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    rows : list of dict
        One summary row per finished task, in task order.
    counts : dict of str to int
        Tasks by status, plus ``resumed`` (skipped: result already there) and ``not run``.
    exit_code : int
        0 all ok, 3 some task failed or did not run (a worker died), 130/143 interrupted.
    lost : int
        Tasks that did not run because their worker process died (no row; a re-run
        computes them).
    """

    folder: Path
    rows: list
    counts: dict
    n_tasks: int
    elapsed_s: float
    executor: str
    exit_code: int
    interrupted: str | None = None
    executed: int = 0
    lost: int = 0
    seed: int | None = None
    seed_origin: str = ""
    unwritten: list = field(default_factory=list)


class _DriverSignals:
    """SIGTERM in the driver raises :class:`SweepInterrupted` (SIGINT keeps raising
    KeyboardInterrupt), so that the driver cancels, cleans up and writes the summary."""

    def __enter__(self):
        self.previous = None
        with contextlib.suppress(ValueError):  # not the main thread
            self.previous = signal.signal(signal.SIGTERM, self._term)
        return self

    @staticmethod
    def _term(signum, frame):
        raise SweepInterrupted("SIGTERM", 143)

    def __exit__(self, *exc):
        if self.previous is not None:
            signal.signal(signal.SIGTERM, self.previous)
        return False


@contextlib.contextmanager
def _quiet_signals():
    """Ignore SIGINT/SIGTERM while the summary is written (a second Ctrl-C should not
    lose the record of what finished)."""
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError):
            previous[sig] = signal.signal(sig, signal.SIG_IGN)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def _folder_lock(folder: Path):
    """An exclusive lock on the sweep folder: one driver per folder, so the driver may
    remove staging files (no other live writer can own them)."""
    import fcntl

    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UsageError(f"{folder}: another cdyn sweep is writing this folder") from None
        yield
    finally:
        os.close(fd)


def _place(task: Task) -> dict:
    """Where a result read back belongs in this sweep (it may have been computed at
    another index of an earlier sweep of the same folder)."""
    return {"index": task.index, "file": task.file_name}


def _adopt_moved_results(folder: Path, tasks: list[Task]) -> int:
    """Rename results computed at another index (a grid point added in front, a sample
    count changed) onto the name of the task with the same input hash, so that resume
    finds them by hash, not by position (issue #8). A file that is some task's own name
    is never moved; each file is moved at most once.

    Returns
    -------
    int
        Number of files renamed.
    """
    names = {t.file_name for t in tasks}
    wanted = {}
    for task in tasks:
        if not (folder / task.file_name).exists():
            wanted.setdefault((task.label, task.input_hash[:10]), task)
    if not wanted:
        return 0
    moved = 0
    for path in sorted(folder.glob("*.h5")):
        if path.name in names or path.name.startswith(TMP_PREFIX):
            continue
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
        _fsync_dir(folder)
    return moved


def remove_temporaries(folder: Path) -> list[Path]:
    """Remove every staging/temporary file (``.cdyn-tmp-*``) in ``folder``."""
    removed = []
    for path in Path(folder).glob(f"{TMP_PREFIX}*"):
        with contextlib.suppress(OSError):
            path.unlink()
            removed.append(path)
    return removed


def warm_compiled_cache(tasks: list[Task]) -> int:
    """Build (or find) the compiled library of every distinct model among ``tasks``, once,
    in the driver, before dispatch: workers then load it from the cache instead of racing
    to compile it. Parameters are runtime arguments of the compiled code, except the
    structural ones (in exponents, substituted before differentiation), so the distinct
    models are the distinct values of the structural parameters.

    Returns
    -------
    int
        Number of distinct models warmed (0 when nothing runs compiled).
    """
    from cdyn.engine.compiled import backend as compiled
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.lambdified import LambdifiedModel
    from cdyn.engine.run.simulate import RunRequest, resolve_options

    run_tasks = [t for t in tasks if t.kind == "run"]
    if not run_tasks:
        return 0
    warmed: set = set()
    structural_of: dict[str, tuple[str, ...]] = {}
    for task in run_tasks:
        # Any exception (a task's bad input, or a bug) is the task's to report when it
        # runs: the warm-up only saves compile time, it must never stop the sweep.
        try:
            spec = task.load()
            options = resolve_options(spec, RunRequest(**task.request))
            if options.backend == "python" or compiled.applicability(
                    options.formulation, "DOP853" if options.method == "auto"
                    else options.method) is not None:
                continue
            if task.spec_text not in structural_of:
                structural_of[task.spec_text] = ConstrainedSystem(spec).structural
            key = (task.spec_text, tuple(str(spec.parameter_values[k])
                                         for k in structural_of[task.spec_text]))
        except Exception:
            continue
        if key in warmed:
            continue
        warmed.add(key)
        with contextlib.suppress(Exception):
            compiled.build(LambdifiedModel(ConstrainedSystem(spec)))
    return len(warmed)


class _Progress:
    """A one-line progress bar over tasks on stderr (only on a terminal)."""

    def __init__(self, total: int, enabled: bool):
        self.total = total
        self.enabled = enabled and sys.stderr.isatty()
        self.started = time.perf_counter()
        self.last = 0.0

    def __call__(self, done: int, failed: int, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self.last < 0.2:
            return
        self.last = now
        frac = done / self.total if self.total else 1.0
        elapsed = now - self.started
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else float("nan")
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        sys.stderr.write(f"\r  [{bar}] {done}/{self.total} tasks, {failed} failed, "
                         f"{rate:.2f} tasks/s, ETA {eta:.0f} s ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.last:
            sys.stderr.write("\r" + " " * 90 + "\r")
            sys.stderr.flush()


def run_sweep(tasks: list[Task], folder: Path, executor, *, force: bool = False,
              progress: bool = True, plan: SweepPlan | None = None) -> SweepOutcome:
    """Run ``tasks`` on ``executor``, skipping finished ones, and write the summary.

    Parameters
    ----------
    tasks : list of Task
    folder : Path
        The sweep folder (created).
    executor : cdyn.engine.batch.executors.Executor
        Not yet started; :func:`run_sweep` enters and closes it.
    force : bool
        Recompute tasks whose result exists.
    plan : SweepPlan, optional
        Recorded in the summary's attributes.

    Raises
    ------
    UsageError
        The folder cannot be created or is locked by another sweep.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create {folder}: {exc.strerror or exc}") from None
    started = time.perf_counter()
    wall_started = time.time() - 1.0  # st_mtime granularity: a margin, not a race
    rows: dict[int, dict] = {}
    resumed = 0
    with _folder_lock(folder):
        if executor.local:
            remove_temporaries(folder)  # left by a killed earlier sweep (we hold the lock)
        if not force:
            _adopt_moved_results(folder, tasks)
        pending = []
        for task in tasks:
            found = None if force else read_result_row(folder / task.file_name)
            if found is not None and found[0] == task.input_hash and not found[1].get(
                    "retryable"):  # a wall-time budget stop is computed again (issue #8)
                rows[task.index] = {**found[1], **_place(task), "resumed": True}
                resumed += 1
            else:
                pending.append(task)
        display = _Progress(len(tasks), progress)
        interrupted: SweepInterrupted | None = None
        executed = 0
        lost: set[int] = set()  # tasks whose worker died: no row (a re-run computes them)
        unwritten: list[dict] = []  # results that could not be written: not run
        if plan is not None and plan.random:
            save_seed(folder, plan.seed)
        try:
            with _DriverSignals():
                try:
                    with executor if pending else contextlib.nullcontext():
                        # After connecting (a wrong --scheduler fails first) and while a
                        # LocalCluster starts; before any task is submitted.
                        if pending:
                            warm_compiled_cache(pending)
                        by_position = {i: t for i, t in enumerate(pending)}
                        results = executor.imap_unordered(execute_task, pending,
                                                          str(folder)) if pending else ()
                        display(len(rows), 0, force=True)
                        for position, row, error in results:
                            task = by_position[position]
                            if type(error).__name__ == "WorkerLost":
                                lost.add(task.index)
                                continue
                            if error is not None:
                                row = _row(task, "failed", f"internal error in the worker: "
                                           f"{type(error).__name__}: {error}")
                            if row.get("not_run"):
                                unwritten.append(row)  # no row: a re-run computes it
                                continue
                            if row["status"] != "interrupted":
                                rows[task.index] = {**row, "resumed": False}
                                executed += 1
                            display(len(rows), sum(r["status"] == "failed"
                                                   for r in rows.values()))
                except KeyboardInterrupt:
                    raise SweepInterrupted("SIGINT", 130) from None
        except SweepInterrupted as exc:
            interrupted = exc
        finally:
            display.close()
        with _quiet_signals():
            if executor.local:
                remove_temporaries(folder)
            # Tasks that finished while the driver was stopping, or whose worker died after
            # publishing its file (their row never arrived), are results like any other:
            # list them (a task found here was not lost).
            for task in tasks:
                if task.index in rows:
                    continue
                found = read_result_row(folder / task.file_name)
                if found is not None and found[0] == task.input_hash:
                    fresh = (folder / task.file_name).stat().st_mtime >= wall_started
                    rows[task.index] = {**found[1], **_place(task), "resumed": not fresh}
                    executed += fresh
                    resumed += not fresh
            ordered = [rows[i] for i in sorted(rows)]
            counts = Counter(r["status"] for r in ordered)
            counts["resumed"] = resumed
            counts["not run"] = len(tasks) - len(ordered)
            write_summary(folder, ordered, tasks, plan, executor.describe(),
                          complete=interrupted is None and not counts["not run"])
    if interrupted is not None:
        code = interrupted.code
    elif counts.get("failed") or counts["not run"]:
        code = 3
    else:
        code = 0
    return SweepOutcome(folder, ordered, dict(counts), len(tasks),
                        time.perf_counter() - started, executor.describe(), code,
                        interrupted.name if interrupted else None, executed,
                        len(lost - rows.keys()) if interrupted is None else 0,
                        plan.seed if plan is not None and plan.random else None,
                        plan.seed_origin if plan is not None else "",
                        sorted(unwritten, key=lambda r: r["index"]))


# --- the summary --------------------------------------------------------------------------
def _columns(rows: list[dict], group: str, first: list[str] = ()) -> list[str]:
    """Column names of ``group``: ``first`` (the swept names, in plan order), then the
    others sorted (rows read back from result files have their keys sorted, so the order of
    arrival must not decide the layout)."""
    names = {k for r in rows for k in r.get(group, {})}
    return [k for k in first if k in names] + sorted(names - set(first))


def write_summary(folder: Path, rows: list[dict], tasks: list[Task], plan: SweepPlan | None,
                  executor: str, complete: bool) -> None:
    """Write ``summary.h5`` and ``summary.csv`` atomically (the driver alone does).

    summary.h5 layout: datasets ``index`` (int), ``file``, ``spec``, ``status``,
    ``message`` (strings), ``resumed`` (bool), each shape (N,); groups ``inputs``,
    ``metrics``, ``cost`` and ``verdicts`` with one float dataset of shape (N,) per
    column (NaN where a task has no value). Root attributes: format, the plan (swept
    names, samples, seed, task kind), counts, and ``all_done`` (False after an interrupt:
    some tasks have no row).
    """
    import h5py

    from cdyn.engine.io.hdf5 import set_attrs, write_atomic

    order = list(tasks[0].inputs()) if tasks else []
    groups = {g: _columns(rows, g, order if g == "inputs" else ())
              for g in ("inputs", "metrics", "cost", "verdicts")}
    counts = Counter(r["status"] for r in rows)
    first = tasks[0] if tasks else None
    attrs = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "cdyn_version": __version__,
        "task": plan.task if plan else (first.kind if first else "run"),
        "swept": json.dumps(list(plan.names) if plan else []),
        "grid": json.dumps({v.name: list(v.values) for v in plan.grid} if plan else {}),
        "random": json.dumps({v.name: str(v.distribution) for v in plan.random}
                             if plan else {}),
        "offsets": json.dumps([v.name for v in (*plan.grid, *plan.random) if v.offset]
                              if plan else []),
        "samples": plan.samples if plan else 1,
        "seed": -1 if plan is None or plan.seed is None else int(plan.seed),
        "n_tasks": len(tasks), "n_rows": len(rows), "all_done": bool(complete),
        "counts": dict(counts), "executor": executor,
        "spec_name": first.spec_name if first else "",
        "spec_text": first.spec_text if first and len({t.spec_text for t in tasks}) == 1
        else "",
    }
    strings = h5py.string_dtype()

    def fill(f):
        set_attrs(f, attrs)
        f.create_dataset("index", data=np.array([r["index"] for r in rows], dtype=np.int64))
        for key in ("file", "spec", "task", "status", "message"):
            f.create_dataset(key, data=[str(r.get(key, "")) for r in rows], dtype=strings)
        f.create_dataset("resumed", data=np.array([bool(r.get("resumed")) for r in rows]))
        for group, names in groups.items():
            g = f.create_group(group)
            for name in names:
                g.create_dataset(name, data=np.array(
                    [float(r.get(group, {}).get(name, np.nan)) for r in rows], dtype=float))

    write_atomic(folder / SUMMARY_H5, fill)
    _write_csv(folder / SUMMARY_CSV, rows, groups)


def _write_csv(path: Path, rows: list[dict], groups: dict[str, list[str]]) -> None:
    fixed = ["index", "file", "spec", "task", "status", "message", "resumed"]
    header = list(fixed)
    keys = []
    for group, names in groups.items():
        for name in names:
            column = name if group in ("inputs", "metrics", "cost") else f"n {name}"
            if column in header:
                column = f"{group}.{name}"
            header.append(column)
            keys.append((group, name))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for r in rows:
        values = [r.get(k, "") for k in fixed]
        values += [_csv_number(r.get(g, {}).get(n)) for g, n in keys]
        writer.writerow(values)
    write_text_atomic(path, buf.getvalue())


def _csv_number(value) -> str:
    return "" if value is None else repr(float(value))


def read_summary(path: Path) -> dict:
    """Read a ``summary.h5`` (or the folder holding it) into plain Python/numpy data.

    Returns
    -------
    dict
        ``attrs`` (dict), ``index``/``status``/``message``/``file`` (arrays, shape (N,))
        and ``inputs``/``metrics``/``cost``/``verdicts`` (dicts of name -> array (N,)).

    Raises
    ------
    UsageError
        Not a sweep folder or summary file.
    """
    import h5py

    path = Path(path)
    if path.is_dir():
        path = path / SUMMARY_H5
    try:
        with h5py.File(path, "r") as f:
            if _text(f.attrs.get("format", "")) != FORMAT:
                raise UsageError(f"{path}: not a cdyn sweep summary")
            out = {"attrs": {k: (_text(v) if isinstance(v, bytes | str) else v)
                             for k, v in f.attrs.items()}, "path": path}
            out["index"] = f["index"][()]
            for key in ("file", "spec", "task", "status", "message"):
                out[key] = np.array([_text(v) for v in f[key][()]], dtype=object)
            for group in ("inputs", "metrics", "cost", "verdicts"):
                out[group] = {k: f[group][k][()] for k in f[group]}
    except OSError:
        raise UsageError(f"{path}: cannot read a sweep summary (run cdyn sweep first)") from None
    return out


def status_table(outcome: SweepOutcome) -> str:
    """The final table: counts by status, where the summary is, throughput."""
    c = outcome.counts
    rate = outcome.executed / outcome.elapsed_s if outcome.elapsed_s > 0 else 0.0
    lines = [f"sweep: {outcome.n_tasks} tasks in {outcome.folder} ({outcome.executor})",
             f"  {'status':<12} {'tasks':>7}"]
    for status in (*STATUSES[:2], "not run"):
        if c.get(status) or status == "ok":
            lines.append(f"  {status:<12} {c.get(status, 0):>7}")
    if c.get("resumed"):
        lines.append(f"  {'(resumed)':<12} {c['resumed']:>7}   already there, not recomputed")
    if outcome.seed is not None:
        where = {"saved": f", reused from {SEED_FILE}",
                 "chosen": f", chosen now and kept in {SEED_FILE}"}.get(outcome.seed_origin, "")
        lines.append(f"  seed         {outcome.seed}{where} (a re-run on this folder draws the "
                     f"same samples; elsewhere give --seed {outcome.seed})")
    lines.append(f"  summary      {outcome.folder / SUMMARY_H5}, {SUMMARY_CSV}")
    lines.append(f"  time         {outcome.elapsed_s:.2f} s, {outcome.executed} executed "
                 f"({rate:.2f} tasks/s)")
    failed = [r for r in outcome.rows if r["status"] == "failed"]
    for r in failed[:5]:
        lines.append(f"  failed       #{r['index']} {_format_inputs(r['inputs'])}: "
                     f"{r['message']}")
    if len(failed) > 5:
        lines.append(f"  failed       ... and {len(failed) - 5} more (see {SUMMARY_CSV})")
    for r in outcome.unwritten[:5]:
        lines.append(f"  not run      #{r['index']} {_format_inputs(r['inputs'])}: "
                     f"{r['message']} (re-run the same command to compute it)")
    if len(outcome.unwritten) > 5:
        lines.append(f"  not run      ... and {len(outcome.unwritten) - 5} more results could "
                     "not be written")
    if outcome.lost:
        lines.append(f"  lost         {outcome.lost} task(s) did not run: a worker process "
                     "died; re-run the same command to compute them")
    if outcome.interrupted:
        lines.append(f"  interrupted  by {outcome.interrupted}: finished results kept; re-run "
                     "the same command to resume")
    return "\n".join(lines)


def _format_inputs(inputs: dict) -> str:
    return ", ".join(f"{k}={v:.6g}" for k, v in inputs.items()) or "(no swept inputs)"


def _clip(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[:limit] + "..."


__all__ = ["Distribution", "SweepPlan", "Task", "Variable", "batch_tasks", "execute_task",
           "make_plan", "make_tasks", "parse_axis", "parse_distribution", "read_summary",
           "run_sweep", "save_seed", "saved_seed", "status_table", "write_summary"]
