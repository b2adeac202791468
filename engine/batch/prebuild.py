"""Compile each distinct model of a sweep once, in the driver, before any task runs."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field

from cdyn.engine.batch.tasks import Task
from cdyn.engine.compiled.build import build, build_family
from cdyn.engine.compiled.constants import applicability
from cdyn.engine.contract.methods import DEFAULT_METHOD
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.numeric.derive import derived_model
from cdyn.engine.run.request import RunRequest, resolve_options

#: The method whose applicability decides for ``method: auto`` (its first choice).
AUTO_METHOD = DEFAULT_METHOD


@dataclass(frozen=True)
class PrebuiltModel:
    """One distinct model of a sweep and its compiled library.

    Attributes
    ----------
    structure : dict of str to str
        The values of its structural parameters (exponents, family sizes such as N), as
        text; empty when it has none.
    tasks : int
        How many of the sweep's tasks use it.
    library : str or None
        The library's cache key; None when building it failed (the tasks then report it).
    cache_hit : bool
        Whether the library was already in the cache.
    """

    structure: dict[str, str]
    tasks: int
    library: str | None
    cache_hit: bool


@dataclass(frozen=True)
class PrebuildReport:
    """What :func:`warm_compiled_cache` did, model by model, in the order first met."""

    models: tuple[PrebuiltModel, ...] = field(default_factory=tuple)

    def __len__(self) -> int:
        """The number of distinct models warmed (0 when nothing runs compiled)."""
        return len(self.models)


def warm_compiled_cache(tasks: list[Task]) -> PrebuildReport:
    """Build (or find) the compiled library of every distinct model among ``tasks``, once,
    in the driver, before dispatch: workers then load it from the cache instead of racing
    to compile it. Parameters are runtime arguments of the compiled code, except the
    structural ones (in exponents, or sizing an indexed family: the ``N`` of ``1..N``),
    which are substituted before differentiation, so the distinct models are the distinct
    values of the structural parameters.

    Returns
    -------
    PrebuildReport
        One entry per distinct model (none when nothing runs compiled).
    """
    first_task: dict[tuple, Task] = {}
    count: dict[tuple, int] = {}
    structure: dict[tuple, dict[str, str]] = {}
    specs: dict[tuple, object] = {}
    # Loading a spec (YAML and sympy) costs milliseconds, which a sweep of 10^5 tasks would
    # pay in the driver before any task starts. A task is loaded only when its group (spec
    # text and run request) has not been seen, or when it overrides a structural parameter
    # or a family size with a value not met before; every other task is counted with the
    # model its structural overrides name.
    names_of: dict[tuple, tuple[str, ...] | None] = {}
    known: dict[tuple, tuple] = {}
    for task in (t for t in tasks if t.kind == "run"):
        group = (task.spec_text, tuple(sorted((k, repr(v)) for k, v in task.request.items())))
        names = names_of.get(group, ())
        if group in names_of and names is None:
            continue  # this group does not run compiled
        quick = (group, tuple((k, task.parameters.get(k)) for k in names))
        if quick in known:
            key = known[quick]
        else:
            # Any exception (a task's bad input, or a bug) is the task's to report when it
            # runs: the warm-up only saves compile time, it must never stop the sweep.
            try:
                spec = task.load()
                options = resolve_options(spec, RunRequest(**task.request))
                method = AUTO_METHOD if options.method == "auto" else options.method
                if options.backend == "python" or applicability(options.formulation,
                                                                method) is not None:
                    names_of[group] = None
                    continue
                # Which parameters are structural follows from the expanded expressions,
                # so from the family sizes (an exponent p may appear only when N > 1).
                structural = ConstrainedSystem(spec).structural
                values = {k: str(spec.parameter_values[k]) for k in structural}
                key = (task.spec_text, tuple(values.items()))
            except Exception:
                continue
            names = tuple(sorted(set(names) | set(spec.index_parameters) | set(structural)))
            names_of[group] = names
            known[(group, tuple((k, task.parameters.get(k)) for k in names))] = key
            if key not in first_task:
                first_task[key], structure[key], specs[key] = task, values, spec
        count[key] = count.get(key, 0) + 1
    models = []
    for key in first_task:
        library, hit = None, False
        with contextlib.suppress(Exception):
            model = derived_model(specs[key])  # a templated family: one library, every N
            built = build_family(model) if hasattr(model, "template") else build(model)
            library, hit = built.key, bool(built.cache_hit)
        models.append(PrebuiltModel(structure[key], count[key], library, hit))
    return PrebuildReport(tuple(models))
