"""C source for one model: its library of the compiled backend.

From the symbolic M, Q, A, b (and phi, [phi_dot; psi], the invariants, the spec's event
functions) :class:`ModelSource`
writes C with common subexpressions eliminated (``sympy.cse``; structurally zero entries are
never computed), after the model descriptor's header (``csrc/cdyn_model.h``), and ends it
with the filled descriptor the drivers library (:mod:`.drivers`, compiled once for every
model) runs the model through. Kept apart from the builder and the loaded library because
it is the only part that needs sympy: a warm run loads its library from the cache and
never imports this module.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import sympy as sp
from sympy.printing.c import C99CodePrinter

from cdyn.engine import __version__
from cdyn.engine.compiled import sources
from cdyn.engine.compiled.constants import CODEGEN_VERSION, Unsupported
from cdyn.engine.spec.options import ANALYTIC_JACOBIAN_MAX_N


class _Printer(C99CodePrinter):
    """C99 with the model's symbols mapped to array entries and small powers multiplied."""

    def __init__(self, names: dict):
        super().__init__({"strict": False})
        self._names = names

    def _print_Symbol(self, expr):
        name = self._names.get(expr)
        if name is not None:
            return name
        return super()._print_Symbol(expr)

    def _print_Pow(self, expr):
        e = expr.exp
        if e.is_Integer and 2 <= abs(int(e)) <= 4:
            base = self.parenthesize(expr.base, 100)
            prod = "*".join([base] * abs(int(e)))
            return f"({prod})" if e > 0 else f"(1.0/({prod}))"
        return super()._print_Pow(expr)


class ModelSource:
    """The expressions of one model in the order the C code uses them.

    The cache key is computed from the model's *inputs* (M, Q, phi, psi, invariants, the
    symbol order) and the source of the code that derives and prints the rest
    (engine/model/, engine/compiled/; the builder adds the drivers' digest, which covers
    the descriptor's header), so a warm run never differentiates:
    A, b, phi_q and [phi_dot; psi] are derived only when the library is generated.
    """

    def __init__(self, model, jacobian: bool = False):
        s = model.system
        #: Whether the library carries the analytic Jacobian of the acceleration (Radau).
        self.jacobian = bool(jacobian) and s.n <= ANALYTIC_JACOBIAN_MAX_N
        self.system = s
        self.n, self.m, self.h = s.n, s.m, s.h
        self.M, self.Q = s.M, s.Q
        self.mass = 0 if s.is_identity_mass else (1 if s.M.is_diagonal() else 2)
        self.phi = s.phi
        self.invariants = [e for e in s.monitored_invariants.values()]
        #: E and w0 of the energy balance (dW/dt = w0 + (M q_dot) . q_ddot), or None.
        self.energy = None if s.energy is None else (s.energy, s.work_rate_terms)
        names = {s.t: "t"}
        for i, (qi, vi) in enumerate(zip(s.q, s.q_dot, strict=True)):
            names[qi] = f"q[{i}]"
            names[vi] = f"qd[{i}]"
        for k, sym in enumerate(model._p_symbols):
            names[sym] = f"p[{k}]"
        self.names = names
        self.n_parameters = len(model._p_symbols)
        #: The spec's event functions g(t, q, q_dot), in the spec's order (none: nev = 0).
        self.events = [e.when for e in getattr(s.spec, "events", ())]

    def key_text(self) -> str:
        """Everything the generated code depends on, as text (hashed for the cache key)."""
        # The symbolic derivation (engine/model/) and the generator and loader of the C code
        # (engine/compiled/): a change to either makes a new library.
        engine = Path(__file__).resolve().parents[1]
        h = hashlib.sha256()
        for package in ("model", "compiled"):
            for path in sorted((engine / package).glob("*.py")):
                h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
        derivation = h.hexdigest()
        parts = [f"codegen {CODEGEN_VERSION} cdyn {__version__} sympy {sp.__version__} "
                 f"derivation {derivation} mass {self.mass} jacobian {self.jacobian}",
                 repr(sorted((str(k), v) for k, v in self.names.items())),
                 *map(_nonzeros, (self.M, self.Q, self.phi, self.system.psi)),
                 str(self.invariants), f"energy {self.system.energy}",
                 f"events {[str(e) for e in self.events]}"]
        return "\n".join(parts)

    def derive(self) -> None:
        s = self.system
        self.A, self.b = s.constraint_equation
        self.g = sp.Matrix.vstack(s.phi_dot, s.psi) if s.m else sp.zeros(0, 1)
        self.phi_q = s.phi_q
        self.J = sp.Matrix.vstack(s.phi_q, s.psi_q_dot) if s.m else sp.zeros(0, s.n)

    def generate(self, drivers_digest: str) -> str:
        """The model's C source; the library reports ``drivers_digest`` (the drivers it was
        generated for: a warm run loads those)."""
        self.derive()
        n, m, h = self.n, self.m, self.h
        printer = _Printer(self.names)
        allowed = set(self.names)
        mass_out = []
        if self.mass == 1:
            mass_out = [(f"M[{i}]", self.M[i, i]) for i in range(n)]
        elif self.mass == 2:
            mass_out = [(f"M[{i * n + j}]", self.M[i, j]) for i in range(n) for j in range(n)
                        if self.M[i, j] != 0]
        nz = [(i, j) for j in range(n) for i in range(m) if self.A[i, j] != 0]
        # M identity or diagonal: A packed, its nonzeros in nz's order (column by column:
        # a_slot the identity); a dense M keeps A m x n row-major (its path is dense)
        packed = self.mass != 2
        a_target = ((lambda e, i, j: f"A[{e}]") if packed
                    else (lambda e, i, j: f"A[{i * n + j}]"))
        terms = (mass_out + [(f"Q[{i}]", self.Q[i]) for i in range(n)]
                 + [(a_target(e, i, j), self.A[i, j]) for e, (i, j) in enumerate(nz)]
                 + [(f"b[{i}]", self.b[i]) for i in range(m)])
        constraints = ([(f"phi[{i}]", self.phi[i]) for i in range(h)]
                       + [(f"g[{i}]", self.g[i]) for i in range(m)])
        invariants = [(f"out[{i}]", e) for i, e in enumerate(self.invariants)]
        energy = [] if self.energy is None else [("out[0]", self.energy[0]),
                                                 ("out[1]", self.energy[1])]
        position = [(f"phi[{i}]", self.phi[i]) for i in range(h)] + [
            (f"PJ[{i * n + j}]", self.phi_q[i, j]) for i in range(h) for j in range(n)
            if self.phi_q[i, j] != 0]
        velocity = [(f"g[{i}]", self.g[i]) for i in range(m)] + [
            (f"J[{i * n + j}]", self.J[i, j]) for i in range(m) for j in range(n)
            if self.J[i, j] != 0]
        # k_first[i]: first row k <= i of the Gram matrix sharing a column with row i.
        first_row_of_col = {}
        for i, j in nz:
            first_row_of_col[j] = min(first_row_of_col.get(j, i), i)
        k_first = []
        for i in range(m):
            cols = [j for r, j in nz if r == i]
            k_first.append(min([first_row_of_col[j] for j in cols] + [i]))
        header = (sources.CSRC / sources.MODEL_HEADER).read_text()
        head = [
            "/* generated by cdyn.engine.compiled.codegen; do not edit */",
            "#include <math.h>",
            "#include <stddef.h>",
            "#ifndef M_PI\n#define M_PI 3.14159265358979323846\n#endif",
            header,
            _int_array("cdyn_nz_row", [i for i, _ in nz]),
            _int_array("cdyn_nz_col", [j for _, j in nz]),
            _int_array("cdyn_k_first", k_first),
            _int_array("cdyn_a_slot", list(range(len(nz)))),
            _function("cdyn_terms", "double t, const double *q, const double *qd, "
                      "const double *p, double *M, double *Q, double *A, double *b",
                      terms, printer, allowed),
            _function("cdyn_constraints", "double t, const double *q, const double *qd, "
                      "const double *p, double *phi, double *g", constraints, printer, allowed),
            _function("cdyn_invariants", "double t, const double *q, const double *qd, "
                      "const double *p, double *out", invariants, printer, allowed),
            _function("cdyn_energy_terms", "double t, const double *q, const double *qd, "
                      "const double *p, double *out", energy, printer, allowed),
            _function("cdyn_position_jac", "double t, const double *q, const double *qd, "
                      "const double *p, double *phi, double *PJ", position, printer, allowed,
                      export=True),
            _function("cdyn_velocity_jac", "double t, const double *q, const double *qd, "
                      "const double *p, double *g, double *J", velocity, printer, allowed,
                      export=True),
        ]
        events = "NULL"
        if self.events:
            head.append(_function("cdyn_events", "double t, const double *q, "
                                  "const double *qd, const double *p, double *out",
                                  [(f"out[{i}]", e) for i, e in enumerate(self.events)],
                                  printer, allowed))
            events = "cdyn_events"
        term_derivatives = acc_jac = "NULL"
        if n <= ANALYTIC_JACOBIAN_MAX_N and self.term_derivatives_wanted and \
                self.system.has_pointwise_term_derivatives:
            # Evaluated here for the analytic Jacobian (called back from Radau), so a warm
            # run (cdyn.engine.run.warm) needs no lambdified model for it either. Without a C
            # translation the library is built without them (the lambdified ones serve).
            try:
                head.append(_function("cdyn_term_derivatives", "double t, const double *q, "
                                      "const double *qd, const double *p, double *D",
                                      _flat_entries("D", self.system.term_derivatives),
                                      _Printer(self.names), allowed, export=True))
                term_derivatives = "cdyn_term_derivatives"
            except Unsupported:
                pass
        if self.jacobian:
            head.append(_function("cdyn_acc_jac", "double t, const double *q, const double *qd, "
                                  "const double *p, double *Jq, double *Jv",
                                  self.acceleration_jacobian(), printer, allowed))
            acc_jac = "cdyn_acc_jac"
        fields = {"abi": "CDYN_MODEL_ABI", "n": n, "m": m, "h": h, "np": self.n_parameters,
                  "ninv": len(self.invariants), "mass": self.mass,
                  "nw": 0 if self.energy is None else 1, "nnz": len(nz),
                  "nz_row": "cdyn_nz_row", "nz_col": "cdyn_nz_col", "k_first": "cdyn_k_first",
                  "a_packed": int(packed), "a_size": len(nz) if packed else m * n,
                  "a_slot": "cdyn_a_slot",
                  "terms": "cdyn_terms", "constraints": "cdyn_constraints",
                  "invariants": "cdyn_invariants", "energy_terms": "cdyn_energy_terms",
                  "position_jac": "cdyn_position_jac", "velocity_jac": "cdyn_velocity_jac",
                  "term_derivatives": term_derivatives, "acc_jac": acc_jac,
                  "nev": len(self.events), "events": events}
        head += self.extra_arrays()
        fields.update(self.extra_fields())
        head += ["static const cdyn_model_t cdyn_model = {\n"
                 + ",\n".join(f"    .{k} = {v}" for k, v in fields.items()) + "\n};",
                 "const cdyn_model_t *cdyn_model_descriptor(void) { return &cdyn_model; }",
                 "/* the drivers library this model was generated for (its digest) */",
                 f'const char *cdyn_model_drivers_digest(void) {{ return "{drivers_digest}"; }}']
        return "\n".join(head) + "\n"

    #: Whether the library carries the derivatives of M, Q, A, b (an active set's library
    #: does not: the Python driver's contact runs use finite differences too).
    term_derivatives_wanted = True

    def extra_arrays(self) -> list[str]:
        """C definitions a subclass's descriptor fields name (none here)."""
        return []

    def extra_fields(self) -> dict:
        """Descriptor fields beyond the model's (none here: they stay 0 / NULL)."""
        return {}

    def acceleration_jacobian(self) -> list[tuple[str, sp.Expr]]:
        """The nonzero entries of d q_ddot/d q (``Jq``) and d q_ddot/d q_dot (``Jv``), n x n
        row-major, from the symbolic Eq. (5). Only ``build(model, jacobian=True)`` asks for
        it, as an independent check of the Jacobian runs use
        (tests/compiled/test_backends.py): its derivation forms K^-1 symbolically: ~105 s
        for the car axis problem, minutes for Example 6C's dependent set, and 0/0 where K
        is singular. Runs get the analytic Jacobian through the driver's Jacobian callback
        instead."""
        from cdyn.engine.model.system import jacobian

        s = self.system
        acc = s.acceleration
        out = []
        for name, J in (("Jq", jacobian(acc, s.q)), ("Jv", jacobian(acc, s.q_dot))):
            out += [(f"{name}[{i * self.n + j}]", J[i, j]) for i in range(self.n)
                    for j in range(self.n) if J[i, j] != 0]
        return out


#: How sympy's C printer marks an expression it cannot translate.
_NOT_SUPPORTED_MARK = re.compile(r"/\* Not supported in C: \*/\s*/\* (\w+) \*/")


def _flat_entries(name: str, matrices: list[sp.Matrix]) -> list[tuple[str, sp.Expr]]:
    """The nonzero entries of ``matrices`` laid end to end, each row-major, as assignments
    to ``name[k]`` (the caller zeroes the buffer: structural zeros are not computed)."""
    out, offset = [], 0
    for matrix in matrices:
        rows, cols = matrix.shape
        out += [(f"{name}[{offset + i * cols + j}]", matrix[i, j]) for i in range(rows)
                for j in range(cols) if matrix[i, j] != 0]
        offset += rows * cols
    return out


def _nonzeros(matrix: sp.Matrix) -> str:
    """A matrix as text, by its nonzero entries (str of a 400 x 400 identity took 2.4 s)."""
    return f"{matrix.shape} " + str(sorted((k, str(v)) for k, v in matrix.todok().items()))


def _int_array(name: str, values: list[int]) -> str:
    body = ", ".join(map(str, values)) if values else "0"
    return f"static const int {name}[{max(1, len(values))}] = {{{body}}};"


def _function(name: str, signature: str, outputs: list, printer: _Printer, allowed: set,
              export: bool = False) -> str:
    lines = [f"{'' if export else 'static '}void {name}({signature})", "{",
             "    (void)t; (void)q; (void)qd; (void)p;"]
    exprs = [sp.sympify(e) for _, e in outputs]
    for e in exprs:
        extra = e.free_symbols - allowed
        if extra:
            raise Unsupported(f"symbols {sorted(map(str, extra))} have no value in generated code")
    if exprs:
        # order="none": the canonical ordering costs ~40% of cse time on large models
        replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("cse_"),
                                       order="none")
        for sym, value in replacements:
            lines.append(f"    const double {sym} = {printer.doprint(value)};")
        for (target, _), value in zip(outputs, reduced, strict=True):
            lines.append(f"    {target} = {printer.doprint(value)};")
    # sympy's C printer marks what it cannot translate with a comment (and with strict off
    # leaves _not_supported empty): either way the code must not reach the compiler.
    unsupported = {type(e).__name__ for e in getattr(printer, "_not_supported", ())}
    unsupported |= set(_NOT_SUPPORTED_MARK.findall("\n".join(lines)))
    if unsupported:
        raise Unsupported("no C translation for " + ", ".join(sorted(unsupported)))
    lines.append("}")
    return "\n".join(lines)
