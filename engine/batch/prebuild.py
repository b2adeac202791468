"""Compile each distinct model of a sweep once, in the driver, before any task runs."""

from __future__ import annotations

import contextlib

from cdyn.engine.batch.tasks import Task
from cdyn.engine.compiled.build import build
from cdyn.engine.compiled.constants import applicability
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.numeric.lambdified import LambdifiedModel
from cdyn.engine.run.request import RunRequest, resolve_options

#: The method whose applicability decides for ``method: auto`` (its first choice).
AUTO_METHOD = "DOP853"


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
            method = AUTO_METHOD if options.method == "auto" else options.method
            if options.backend == "python" or applicability(options.formulation,
                                                            method) is not None:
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
            build(LambdifiedModel(ConstrainedSystem(spec)))
    return len(warmed)
