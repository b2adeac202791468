"""C source of a sensitivity library: a model's library with the derivatives its forward
sensitivities need, for the compiled backend (csrc/uk_sens.c integrates them).

The same symbolic terms as the Python backend's
:class:`~cdyn.engine.numeric.sensitivity.SensitivityTerms` (the differentiated KKT system
of Eq. (5), module docstring there), generated as two C functions after the model's own
(:class:`~.codegen.ModelSource`, unchanged):

- ``cdyn_sens_kkt(t, q, qd, p, w, mu, out)``: the (n + m) x (2n + np) Jacobian, by q,
  q_dot and every parameter, of the KKT rows ``Q - M w + A^T mu`` and ``b - A w`` (b as
  the model derives it; uk_sens.c adds Baumgarte's correction at run time);
- ``cdyn_sens_constraint_derivatives(t, q, qd, p, out)``: phi_q, phi_p, g_q, g_q_dot, g_p
  (g = [phi_dot; psi]): Baumgarte's correction and the projection of S.

They are exported through ``cdyn_sens_model_descriptor()`` (``cdyn_sens_model_t``,
csrc/cdyn_model.h). A separate library, built only when a run asks for sensitivities:
plain libraries, their cache keys and their speed do not change.
"""

from __future__ import annotations

import sympy as sp

from cdyn.engine.compiled.codegen import ModelSource, _function, _Printer
from cdyn.engine.model.system import jacobian
from cdyn.engine.numeric.sensitivity import _without_deltas


class SensitivitySource(ModelSource):
    """The model's C source followed by its sensitivity derivatives (see the module)."""

    def key_text(self) -> str:
        return super().key_text() + "\nforward sensitivities: kkt, constraint derivatives"

    def generate(self, drivers_digest: str) -> str:
        code = super().generate(drivers_digest)  # derives A, b, g, phi_q too
        s = self.system
        n, m, h = self.n, self.m, self.h
        p_s = [sym for sym in self.names if self.names[sym].startswith("p[")]
        p_s.sort(key=lambda sym: int(self.names[sym][2:-1]))
        # plain symbols (the C printer maps Symbols, not Dummies), named apart from the
        # spec's (whose names are identifiers without the double underscore)
        w = sp.symbols(f"cdyn__w0:{n}")
        mu = sp.symbols(f"cdyn__mu0:{max(m, 1)}")[:m]
        names = dict(self.names)
        names.update({wi: f"w[{i}]" for i, wi in enumerate(w)})
        names.update({mi: f"mu[{i}]" for i, mi in enumerate(mu)})
        by = list(s.q) + list(s.q_dot) + p_s
        W = sp.Matrix(w)
        rows = self.Q - self.M * W
        if m:
            rows = rows + self.A.T * sp.Matrix(mu)
            rows = sp.Matrix.vstack(rows, self.b - self.A * W)
        R0 = _without_deltas(jacobian(rows, by))
        g = self.g
        cons = [self.phi_q, jacobian(self.phi, p_s), jacobian(g, list(s.q)),
                jacobian(g, list(s.q_dot)), jacobian(g, p_s)] if m else []
        cons = [_without_deltas(c) for c in cons]
        printer = _Printer(names)
        allowed = set(names)
        kkt = _flat(R0, "out", 0)
        flat, offset = [], 0
        for c in cons:
            flat += _flat(c, "out", offset)
            offset += c.shape[0] * c.shape[1]
        parts = [
            _function("cdyn_sens_kkt", "double t, const double *q, const double *qd, "
                      "const double *p, const double *w, const double *mu, double *out",
                      kkt, printer, allowed).replace(
                          "(void)p;", "(void)p; (void)w; (void)mu;", 1),
            _function("cdyn_sens_constraint_derivatives", "double t, const double *q, "
                      "const double *qd, const double *p, double *out", flat, printer,
                      allowed),
            "static const cdyn_sens_model_t cdyn_sens_model = {\n"
            f"    .abi = CDYN_MODEL_ABI, .n = {n}, .m = {m}, .h = {h}, "
            f".np = {self.n_parameters},\n"
            "    .kkt = cdyn_sens_kkt,\n"
            "    .constraint_derivatives = cdyn_sens_constraint_derivatives\n};",
            "const cdyn_sens_model_t *cdyn_sens_model_descriptor(void) "
            "{ return &cdyn_sens_model; }",
        ]
        return code + "\n".join(parts) + "\n"


def _flat(matrix: sp.Matrix, name: str, offset: int) -> list[tuple[str, sp.Expr]]:
    """The nonzero entries of ``matrix`` as assignments to ``name[offset + i cols + j]``
    (the drivers zero the buffer once: structural zeros are never written)."""
    rows, cols = matrix.shape
    return [(f"{name}[{offset + i * cols + j}]", matrix[i, j]) for i in range(rows)
            for j in range(cols) if matrix[i, j] != 0]
