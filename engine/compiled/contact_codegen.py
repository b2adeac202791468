"""The library of one active set of unilateral rows, for the compiled contact runs.

A unilateral row held at g = 0 is, while it is active, one more holonomic constraint of
Eq. (5): its row G = dg/dq joins A and -rest joins b (engine/model/unilateral.py), exactly
as the Python driver's :meth:`cdyn.engine.integrate.contact.Contacts.install` appends
them (after the model's own rows, in the rows' order). :class:`ActiveSetSource` generates
the model's library with the active rows' gaps appended to phi, so that every C driver and
formulation (projection onto g = 0 included) runs the smooth phase between two
transitions unchanged, and with k extra event functions after the spec's, one per row:

- a free row's gap g (falling: an impact);
- an active row's release function, the contact force of the row (its multiplier in
  Eq. (5)), which the drivers compute (csrc/uk_unilateral.c: the descriptor's nrel,
  rel_event, rel_row); falling: a release.

Each distinct active set is one small library in the cache (its key hashes the set and
the gaps), built the first time a run reaches the set. A model with nonholonomic rows is
not served: their rows of A come after phi's, where the Python driver's order puts the
active rows last (the rank calibration is of that order).
"""

from __future__ import annotations

import sympy as sp

from cdyn.engine.compiled.build import build_source
from cdyn.engine.compiled.codegen import ModelSource, _int_array
from cdyn.engine.compiled.constants import Unsupported
from cdyn.engine.compiled.library import CompiledLibrary

#: Why a spec with unilateral rows and nonholonomic constraints runs on Python.
NONHOLONOMIC_REASON = ("the compiled backend runs unilateral rows only beside holonomic "
                       "constraints (with nonholonomic rows the Python backend runs it)")


class ActiveSetSource(ModelSource):
    """The C source of ``model`` with the unilateral rows ``active`` (bool per row) held
    (see the module).

    Parameters
    ----------
    model : LambdifiedModel
        The run's symbolic model (its spec's ``unilateral`` rows).
    active : sequence of bool, length k
    """

    term_derivatives_wanted = False

    def __init__(self, model, active):
        super().__init__(model, False)
        from cdyn.engine.model.unilateral import unilateral_terms

        s = self.system
        if s.u:
            raise Unsupported(NONHOLONOMIC_REASON)
        self.unilateral = terms = unilateral_terms(s.spec)
        self.active = tuple(bool(a) for a in active)
        self.on = [i for i, a in enumerate(self.active) if a]
        na = len(self.on)
        self.h, self.m = s.h + na, s.m + na
        if na:
            self.phi = sp.Matrix.vstack(s.phi, sp.Matrix([terms.gap[i] for i in self.on]))
        #: the spec's events, then one transition function per row (0: computed in C)
        self.n_spec_events = len(self.events)
        self.events = self.events + [sp.Integer(0) if a else terms.gap[i]
                                     for i, a in enumerate(self.active)]

    def key_text(self) -> str:
        return "\n".join([super().key_text(), f"active set {self.active}",
                          f"gaps {[str(g) for g in self.unilateral.gap]}"])

    def derive(self) -> None:
        super().derive()
        if not self.on:
            return
        s, terms, on = self.system, self.unilateral, self.on
        G = sp.Matrix([[terms.G[i, j] for j in range(s.n)] for i in on])
        g_dot = G * sp.Matrix(s.q_dot) + sp.Matrix([terms.g_t[i] for i in on])
        rest = sp.Matrix([-terms.rest[i] for i in on])
        self.A = sp.Matrix.vstack(self.A, G) if s.m else G
        self.b = sp.Matrix.vstack(self.b, rest) if s.m else rest
        self.g = sp.Matrix.vstack(self.g, g_dot) if s.m else g_dot
        self.phi_q = sp.Matrix.vstack(self.phi_q, G) if s.h else G
        self.J = sp.Matrix.vstack(self.J, G) if s.m else G

    def release_rows(self) -> tuple[list[int], list[int]]:
        """(event index, row of A) of each active row's release function."""
        m0 = self.system.m
        return ([self.n_spec_events + i for i in self.on],
                [m0 + j for j in range(len(self.on))])

    def extra_arrays(self) -> list[str]:
        events, rows = self.release_rows()
        return [_int_array("cdyn_rel_event", events), _int_array("cdyn_rel_row", rows)]

    def extra_fields(self) -> dict:
        return {"nrel": len(self.on), "rel_event": "cdyn_rel_event",
                "rel_row": "cdyn_rel_row"}


class _ActiveSetModel:
    """The sizes an active set's library is checked against (CompiledLibrary): the
    model's, with the active rows among the holonomic constraints."""

    def __init__(self, model, n_active: int):
        self.n, self.m, self.h = model.n, model.m + n_active, model.h + n_active
        self.p = model.p
        self.invariant_names = model.invariant_names
        self.has_energy = model.has_energy


def build_active_set(model, active) -> CompiledLibrary:
    """Generate, compile (or find in the cache) and load the library of ``model`` with
    the unilateral rows ``active`` held (see the module).

    Raises
    ------
    Unsupported
        No C compiler, nonholonomic rows, an expression without a C translation, or a
        failed compilation.
    """
    return build_source(lambda: ActiveSetSource(model, active), model,
                        lambda source: _ActiveSetModel(model, len(source.on)))
