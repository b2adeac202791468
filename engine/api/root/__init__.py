"""cdyn: a batch simulator for constrained mechanical systems (the Udwadia-Kalaba
equation of motion), as a Python library.

>>> import cdyn
>>> result = cdyn.run("pendulum.yaml", t_end=5)      # doctest: +SKIP
>>> result.t.shape, result.q.shape                   # doctest: +SKIP

Functions: :func:`load` (a spec, with overrides), :func:`check`, :func:`equations`,
:func:`run`, :func:`equilibria`, :func:`sweep`, :func:`batch`, :func:`workprecision`,
:func:`plot` (:func:`plots` lists them), :func:`animate`, :func:`open_result`, :func:`open_sweep`,
:func:`cache_info`, :func:`clear_cache`: one per ``cdyn`` command; results:
:class:`Result`, :class:`Equilibria`, :class:`EquilibriumSet`, :class:`SweepResult`,
:class:`WorkPrecision`; errors: :class:`CdynError` (its subclasses :class:`SpecError`,
:class:`UsageError` with :class:`OptionError` for a bad run option, and
:class:`NumericalError`), warnings: :class:`SpecWarning`. Documented in docs/tutorial.md.

This file is the ``cdyn`` package itself (pyproject.toml maps ``cdyn`` to this folder;
``cdyn.engine`` and ``cdyn.cli`` have their own entries). Python runs it before any
``cdyn.engine`` module, including in a warm ``cdyn run`` that must import no sympy: so it
imports nothing, and each public name is imported from :mod:`cdyn.engine.api` on first
use (PEP 562 ``__getattr__``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

#: Public name -> the module of cdyn.engine that defines it.
_EXPORTS = {
    "load": "cdyn.engine.api.loading",
    "check": "cdyn.engine.api.loading",
    "equations": "cdyn.engine.api.loading",
    "SpecWarning": "cdyn.engine.api.loading",
    "run": "cdyn.engine.api.running",
    "Result": "cdyn.engine.api.result",
    "Events": "cdyn.engine.api.result",
    "open_result": "cdyn.engine.api.result",
    "fit": "cdyn.engine.api.fitting",
    "equilibria": "cdyn.engine.api.equilibria",
    "Equilibria": "cdyn.engine.api.equilibria",
    "EquilibriumSet": "cdyn.engine.api.equilibria",
    "modes": "cdyn.engine.api.modes",
    "Modes": "cdyn.engine.api.modes",
    "continuation": "cdyn.engine.api.continuation",
    "Continuation": "cdyn.engine.api.continuation",
    "sweep": "cdyn.engine.api.sweeping",
    "SweepResult": "cdyn.engine.api.sweeping",
    "batch": "cdyn.engine.api.sweeping",
    "open_sweep": "cdyn.engine.api.sweeping",
    "workprecision": "cdyn.engine.api.workprecision",
    "WorkPrecision": "cdyn.engine.api.workprecision",
    "plot": "cdyn.engine.api.figures",
    "plots": "cdyn.engine.api.figures",
    "animate": "cdyn.engine.api.figures",
    "cache_info": "cdyn.engine.api.cache",
    "clear_cache": "cdyn.engine.api.cache",
    "OptionError": "cdyn.engine.run.request",
    "Spec": "cdyn.engine.spec.document",
    "CdynError": "cdyn.engine.errors",
    "SpecError": "cdyn.engine.errors",
    "UsageError": "cdyn.engine.errors",
    "NumericalError": "cdyn.engine.errors",
    "__version__": "cdyn.engine",
}

__all__ = [
    "load", "check", "equations", "run", "equilibria", "modes", "Modes", "continuation",
    "Continuation", "sweep", "batch",
    "workprecision", "plot", "plots", "animate", "cache_info", "clear_cache", "open_result",
    "open_sweep", "fit",
    "Spec", "Result", "Events", "Equilibria", "EquilibriumSet", "SweepResult", "WorkPrecision",
    "SpecWarning", "CdynError", "SpecError", "UsageError", "OptionError", "NumericalError",
    "__version__",
]

if TYPE_CHECKING:  # what type checkers and IDEs see; at run time, __getattr__ below
    from cdyn.engine import __version__
    from cdyn.engine.api.cache import cache_info, clear_cache
    from cdyn.engine.api.continuation import Continuation, continuation
    from cdyn.engine.api.equilibria import Equilibria, EquilibriumSet, equilibria
    from cdyn.engine.api.figures import animate, plot, plots
    from cdyn.engine.api.fitting import fit
    from cdyn.engine.api.loading import SpecWarning, check, equations, load
    from cdyn.engine.api.modes import Modes, modes
    from cdyn.engine.api.result import Events, Result, open_result
    from cdyn.engine.api.running import run
    from cdyn.engine.api.sweeping import SweepResult, batch, open_sweep, sweep
    from cdyn.engine.api.workprecision import WorkPrecision, workprecision
    from cdyn.engine.errors import CdynError, NumericalError, SpecError, UsageError
    from cdyn.engine.run.request import OptionError
    from cdyn.engine.spec.document import Spec


def __getattr__(name: str):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'cdyn' has no attribute '{name}'") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
