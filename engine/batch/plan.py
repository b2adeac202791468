"""What a sweep sweeps: the :class:`SweepPlan` (grid axes, random variables, samples,
seed, task kind) merged from the command-line flags and the spec's ``sweep:`` section, and
the seed kept in a sweep folder.

The tasks are the Cartesian product of the grid axes (first axis slowest), times
``samples`` draws of the random variables (one :class:`numpy.random.Generator` seeded with
``seed``, the same draws at every grid point).
"""

from __future__ import annotations

import difflib
import itertools
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.io.hdf5 import write_text_atomic
from cdyn.engine.io.units import ratio
from cdyn.engine.spec.sweep_syntax import MAX_TASKS, TASK_KINDS, Variable, parse_variable

#: The seed of a Monte Carlo sweep, kept in its folder: an unseeded sweep re-run on the
#: same folder draws the same samples (so it resumes).
SEED_FILE = "sweep-seed"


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
    #: The units of the swept names the spec's `units` gives (a velocity's follows from
    #: its coordinate's and t's), by name: the summary's column attributes.
    units: dict = field(default_factory=dict, compare=False)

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
    variables = _variables(section, grid, random, initial)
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
    _check_draws(draws, samples, seed)
    if draws and seed is None:
        # An unseeded Monte Carlo sweep could never be resumed or repeated: pick a seed and
        # record it (in the summary's attributes) instead of drawing from the OS each time.
        seed, origin = int(np.random.SeedSequence().entropy % 2**63), "chosen"
    if not variables:
        raise UsageError("sweep: nothing to sweep; give --grid NAME=START:STOP:NUM, --random "
                         "or --initial (or a sweep: section in the spec)")
    plan = SweepPlan(grid=axes, random=draws, samples=samples or 1, seed=seed, task=task,
                     seed_origin=origin if draws else "",
                     units=swept_units(getattr(spec, "units", {}), [v.name for v in variables]))
    if plan.size > MAX_TASKS:
        raise UsageError(f"sweep: {plan.size} tasks exceed the limit of {MAX_TASKS}")
    return plan


def swept_units(units: dict[str, str], names) -> dict[str, str]:
    """The unit of each swept name the spec's `units` gives: a parameter's as written, an
    initial value's (``q.X``) its coordinate's, an initial velocity's (``q_dot.X``)
    coordinate unit / t's."""
    out = {}
    for name in names:
        kind, _, coordinate = name.rpartition(".")
        if not kind and name in units:
            out[name] = units[name]
        elif kind == "q" and coordinate in units:
            out[name] = units[coordinate]
        elif kind == "q_dot" and coordinate in units and "t" in units:
            out[name] = ratio(units[coordinate], units["t"])
    return out


#: Where each kind of swept variable comes from: (flag, the ``sweep:`` key, ``random``
#: argument of parse_variable: False an axis, True a distribution, None either).
_KINDS = (("--grid", "grid", False), ("--random", "random", True),
          ("--initial", "initial", None))


def _variables(section: dict, grid: list[str] | None, random: list[str] | None,
               initial: list[str] | None) -> list[Variable]:
    """The swept variables: each flag kind given replaces the section's entries of its
    kind (grid, then random, then initial)."""
    variables: list[Variable] = []
    for (flag, key, kind), given in zip(_KINDS, (grid, random, initial), strict=True):
        if given is not None:
            variables += [parse_variable(text, flag, random=kind) for text in given]
        else:
            variables += list(section.get(key, ()))
    return variables


def _check_draws(draws: tuple[Variable, ...], samples: int | None, seed: int | None) -> None:
    """Refuse samples without random variables (or the reverse) and out-of-range numbers."""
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
    """Refuse a swept name the spec does not have (or cannot sweep for ``task``)."""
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
