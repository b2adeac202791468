"""What a worker reuses between the tasks of one spec: the derived model, its compiled
library and the consistent initial state.

The tasks of a sweep differ only in parameter values and initial data. Parameters are
runtime arguments of the lambdified functions and of the compiled library (the vector
``p``); only the structural ones (in exponents) are substituted before the derivation.
So a worker derives the model of a spec once (:class:`WorkerCache`) and runs every later
task of the same spec on a :class:`TaskModel`: the shared functions and library with that
task's own :class:`~cdyn.engine.spec.document.Spec` and parameter vector. Each task still
loads its own Spec (its initial values, options, messages and checks are exactly a cold
run's); the cache is keyed by everything the derivation reads of it (the spec text and
source, the coordinates and parameter names, the symbolic fields, the values of the
structural parameters), so a spec whose fields change with a parameter (an indexed family
over a swept count) derives a new model.

The consistent initial state is a function of the initial data, ``t_start`` and the values
of the parameters that occur in phi, psi or M: a sweep over a force parameter solves it
once. It is reused only on the compiled backend, as a warm run's (the Python backend
solves it again, see :func:`cdyn.engine.run.simulate.simulate`).
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from typing import TYPE_CHECKING

import numpy as np

from cdyn.engine.numeric.interface import NumericModel

if TYPE_CHECKING:
    from cdyn.engine.numeric.initial import InitialState
    from cdyn.engine.spec.document import Spec

#: Models kept per worker (distinct specs or structural values), least recently used out.
MAX_MODELS = 4
#: Initial states kept per model.
MAX_STATES = 1024


class TaskSystem:
    """A derived :class:`~cdyn.engine.model.system.ConstrainedSystem` seen with one task's
    spec: ``spec`` and :meth:`parameter_substitution` are the task's, every derived
    expression is the shared system's (derived once, with the parameters symbolic)."""

    def __init__(self, system, spec: Spec):
        self._system = system
        self.spec = spec

    def parameter_substitution(self) -> dict:
        return self.spec.parameter_substitution()

    def __getattr__(self, name):
        if name.startswith("__") or name == "_system":
            raise AttributeError(name)
        return getattr(self._system, name)


class TaskModel(NumericModel):
    """The shared model of a spec with one task's Spec and parameter vector ``p`` (k,).

    Every evaluation is the shared model's (its functions take ``p`` as an argument);
    ``library_key`` names the compiled library a run of the shared model loaded (None
    until one has), so the backend loads it by key instead of generating its code again.
    """

    def __init__(self, base: NumericModel, spec: Spec, library_key: str | None):
        self._base = base
        self.system = TaskSystem(base.system, spec)
        self.n, self.h, self.u, self.m = base.n, base.h, base.u, base.m
        self.coordinates = base.coordinates
        self.is_identity_mass = base.is_identity_mass
        # set here: NumericModel's class default (False) would hide the base's from
        # __getattr__, and a task would then run without its energy balance's W state
        self.has_energy = base.has_energy
        self.parameter_names = base.parameter_names
        self.p = np.array([float(spec.parameter_values[k]) for k in self.parameter_names])
        self.library_key = library_key
        #: The WorkerCache entry's key (set by WorkerCache.model).
        self.cache_key: tuple | None = None

    def invariant_gradient(self, t, q, q_dot, p):
        # defined here: NumericModel's default (None) would hide a templated family's
        # exact gradient from __getattr__, and a sweep's relative invariant drift would
        # take forward differences where a single run does not
        return self._base.invariant_gradient(t, q, q_dot, p)

    def __getattr__(self, name):
        if name.startswith("__") or name == "_base":
            raise AttributeError(name)
        return getattr(self._base, name)


class _Entry:
    """One derived model: the lambdified model, its library key, the names of the
    parameters the initial state depends on, and the states solved so far."""

    def __init__(self, base: NumericModel):
        self.base = base
        self.library_key: str | None = None
        system = base.system
        if hasattr(base, "template"):
            # a templated family has no expanded phi: every parameter may move the
            # initial state (a state is reused only for the same parameter vector)
            self.initial_parameters = tuple(range(len(base.parameter_names)))
            self.states: OrderedDict = OrderedDict()
            return
        symbols = set()
        for piece in (system.phi, system.psi, system.M):
            symbols |= piece.free_symbols
        self.initial_parameters = tuple(
            i for i, name in enumerate(base.parameter_names)
            if system.spec.parameters[name] in symbols)
        self.states: OrderedDict = OrderedDict()


def _copy(state: InitialState) -> InitialState:
    """A copy of ``state`` that shares nothing mutable with it (its warnings are frozen)."""
    return dataclasses.replace(
        state, q0=state.q0.copy(), q_dot0=state.q_dot0.copy(), q_given=state.q_given.copy(),
        q_dot_given=state.q_dot_given.copy(), solved=list(state.solved),
        moved=list(state.moved), residuals=dict(state.residuals), notes=list(state.notes),
        warnings=list(state.warnings))


def _symbolic_key(spec: Spec) -> tuple:
    """Everything of ``spec`` that the derivation reads (hashable; sympy compares the
    expressions structurally)."""
    def frozen(matrix):
        # shape and entries: equal exactly when the matrices are (an ImmutableMatrix,
        # which compares the same, costs ~0.2 ms to build, twice per task)
        return None if matrix is None else (tuple(matrix.shape), tuple(matrix))

    return (spec.source, spec.text, spec.coordinates, tuple(spec.parameters),
            frozen(spec.forces), frozen(spec.mass), spec.potential, spec.kinetic_energy,
            spec.dissipation, tuple(spec.holonomic), tuple(spec.nonholonomic),
            tuple(spec.invariants.items()))


def _initial_key(spec: Spec, entry: _Entry, p: np.ndarray) -> tuple:
    """What :func:`~cdyn.engine.numeric.initial.consistent_initial_state` reads, beyond the
    model: the given values and guess (as the floats it uses), how an inconsistent start
    is treated, t_start and the parameters of phi, psi and M."""
    init = spec.initial

    def values(mapping):
        return tuple(sorted((k, float(v)) for k, v in mapping.items()))

    return (values(init.q), values(init.q_dot), values(init.guess), init.consistency,
            float(init.tolerance), float(spec.simulate.t_start),
            tuple(float(p[i]) for i in entry.initial_parameters))


class WorkerCache:
    """The models and initial states a worker process has derived (see the module
    docstring). One per process; plain memory, never shared."""

    def __init__(self):
        self._models: OrderedDict = OrderedDict()
        #: (source, text) -> names of the structural parameters (found at the first
        #: derivation of that text; the symbolic key tells whether they still apply).
        self._structural: dict = {}
        #: Models derived and tasks that reused one (for tests and benchmarks).
        self.derived = 0
        self.reused = 0

    def model(self, spec: Spec) -> tuple[TaskModel, InitialState | None]:
        """The model of ``spec`` (derived now, or the shared one of an earlier task) and
        the initial state solved for the same inputs, if one was (a copy)."""
        key, entry = self._entry(spec)
        model = TaskModel(entry.base, spec, entry.library_key)
        model.cache_key = key  # what keep() files the run's findings under
        state = entry.states.get(_initial_key(spec, entry, model.p))
        return model, (_copy(state) if state is not None else None)

    def keep(self, spec: Spec, model: TaskModel, state: InitialState,
             library_key: str | None) -> None:
        """Record what a finished run of ``model`` found: the compiled library it ran
        on and, on that library, its initial state."""
        key = model.cache_key if model.cache_key is not None else self._key(spec)
        entry = self._models.get(key)
        if entry is None or library_key is None:
            return
        entry.library_key = library_key
        states = entry.states
        states[_initial_key(spec, entry, model.p)] = _copy(state)
        while len(states) > MAX_STATES:
            states.popitem(last=False)

    def _key(self, spec: Spec) -> tuple:
        structural = self._structural.get((spec.source, spec.text), ())
        values = tuple(str(spec.parameter_values[k]) for k in structural
                       if k in spec.parameter_values)
        return (_symbolic_key(spec), structural, values)

    def _entry(self, spec: Spec) -> tuple[tuple, _Entry]:
        key = self._key(spec)
        entry = self._models.get(key)
        if entry is not None:
            self._models.move_to_end(key)
            self.reused += 1
            return key, entry
        from cdyn.engine.model.system import ConstrainedSystem
        from cdyn.engine.numeric.derive import derived_model
        from cdyn.engine.numeric.lambdified import LambdifiedModel

        # a run with forward sensitivities differentiates the expanded system (a templated
        # family's model has none; as run.simulate)
        family = derived_model(spec, templated=not spec.simulate.sensitivities) \
            if spec.index_parameters else None
        if hasattr(family, "template"):
            # a templated family (one library for every N): no expanded derivation; its
            # key is its expanded spec's, one entry per N
            entry = _Entry(family)
            self._models[key] = entry
            self.derived += 1
            while len(self._models) > MAX_MODELS:
                self._models.popitem(last=False)
            return key, entry
        system = family.system if family is not None else ConstrainedSystem(spec)
        text_key = (spec.source, spec.text)
        if self._structural.get(text_key, ()) != system.structural:
            self._structural[text_key] = system.structural
            key = self._key(spec)
        entry = _Entry(family if family is not None else LambdifiedModel(system))
        self._models[key] = entry
        self.derived += 1
        while len(self._models) > MAX_MODELS:
            self._models.popitem(last=False)
        return key, entry


__all__ = ["MAX_MODELS", "MAX_STATES", "TaskModel", "TaskSystem", "WorkerCache"]
