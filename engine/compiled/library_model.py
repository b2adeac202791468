"""The numeric model of a compiled run: :class:`LibraryModel`, the library's evaluations
behind the :class:`~cdyn.engine.numeric.interface.NumericModel` interface, the base model's
names and sizes (and, on a cold run, its symbolic system) beside them."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from cdyn.engine.numeric.interface import NumericModel

if TYPE_CHECKING:
    from cdyn.engine.compiled.library import CompiledLibrary


class LibraryModel(NumericModel):
    """The numeric model a compiled run reads: its evaluations from the library, and
    explicitly from ``base`` (the lambdified or warm model) only what the library lacks
    (the invariants one state at a time, term derivatives it has no C translation of, the
    symbolic system of cold initial data).

    Parameters
    ----------
    base : NumericModel
    library : CompiledLibrary
    """

    def __init__(self, base: NumericModel, library: CompiledLibrary):
        self.base, self.library = base, library
        self.n, self.h, self.u, self.m = base.n, base.h, base.u, base.m
        self.coordinates = base.coordinates
        self.is_identity_mass = base.is_identity_mass
        self.parameter_names = base.parameter_names
        self.p = base.p
        self.invariant_names = base.invariant_names
        self.has_energy = library.nw == 1
        self.energy = library.energy
        self.energy_samples = library.energy_samples
        self.has_term_derivatives = base.has_term_derivatives
        self.dynamics = library.terms
        self.position_constraints = library.position_constraints
        self.velocity_constraints = library.velocity_constraints
        self.constraint_jacobian_max = library.constraint_jacobian_max
        self.invariant_gradient = library.invariant_gradient
        self.mass = library.mass

    @property
    def term_derivatives(self) -> Callable | None:
        """The library's term derivatives, else the base model's (None where it has none)."""
        if self.library.has_term_derivatives and self.base.has_term_derivatives:
            return self.library.term_derivatives
        return self.base.term_derivatives

    @property
    def _invariant_functions(self) -> Callable | None:
        return self.base._invariant_functions

    @property
    def system(self):
        """The symbolic system (cold runs' initial data read the spec through it)."""
        return self.base.system
