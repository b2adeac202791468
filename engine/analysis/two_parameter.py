"""``cdyn continue --param2 NAME2=START2:STOP2``: a fold or Hopf point continued in two
parameters, which draws the stability boundary in the parameter plane.

The one-parameter run (NAME at the spec's value of NAME2 replaced by START2) finds the
folds and Hopf points; each is then followed in (p, p2) on the defining system

    F(q, lam, p, p2) = 0,   g(q, lam, p, p2) = 0,

with g = det dF/d(q, lam) for a fold (zero where the branch turns) and g = Re lam_c for a
Hopf point (lam_c: the complex root of Eq. (125) with Im > 0 nearest the imaginary axis),
by the same pseudo-arclength tracer (:mod:`.branches`; the arclength weighs q, p and p2),
from START2 to STOP2. dF/d(q, lam, p, p2) is the symbolic Jacobian; the row of g is
differentiated by central differences. Branch points and flutter points are not continued.

The document gains ``"parameter2": NAME2`` and ``"curves": [{"kind": "fold"|"hopf",
"points": [{"p", "p2", "q": {...}, "frequency"}]}]``.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.analysis.branches import Tracer
from cdyn.engine.analysis.continuation import Continuation
from cdyn.engine.analysis.continuation_model import ContinuationModel

#: Central-difference step of the test function's row (relative to 1 + |y_i|).
FD_STEP = 1e-6
#: The kinds of special point continued in two parameters.
CONTINUED = ("fold", "hopf")


class _Defining:
    """The defining system of a fold or Hopf curve as a model the tracer can follow:
    y = (q, lam, p, p2), F = [F; g] (E + 1,), J (E + 1, N + 2)."""

    def __init__(self, model: ContinuationModel, kind: str):
        self.model, self.kind = model, kind
        self.n, self.N, self.E = model.n, model.N + 1, model.E + 1

    def _inner(self, y: np.ndarray) -> np.ndarray:
        self.model.p2 = (float(y[-1]),)
        return y[:-1]

    def g(self, y: np.ndarray) -> float:
        x = self._inner(y)
        if self.kind == "fold":
            Jx = self.model.J(x)[:, :-1]
            return float(np.linalg.det(Jx)) if Jx.shape[0] == Jx.shape[1] else np.nan
        roots = self.model.eigenvalues(x)
        upper = roots[roots.imag > 1e-9 * (1 + np.abs(roots))]
        return float(upper[np.argmin(np.abs(upper.real))].real) if len(upper) else np.nan

    def F(self, y: np.ndarray) -> np.ndarray:
        x = self._inner(y)
        return np.concatenate([self.model.F(x), [self.g(y)]])

    def J(self, y: np.ndarray) -> np.ndarray:
        x = self._inner(y)
        top = np.hstack([self.model.J(x), self.model.dF_dp2(x)[:, None]])
        row = np.zeros(len(y))
        for i in range(len(y)):
            h = FD_STEP * (1 + abs(y[i]))
            a, b = y.copy(), y.copy()
            a[i] += h
            b[i] -= h
            row[i] = (self.g(a) - self.g(b)) / (2 * h)
        self._inner(y)
        return np.vstack([top, row])

    def frequency(self, y: np.ndarray) -> float | None:
        if self.kind != "hopf":
            return None
        roots = self.model.eigenvalues(self._inner(y))
        upper = roots[roots.imag > 1e-9 * (1 + np.abs(roots))]
        return float(abs(upper[np.argmin(np.abs(upper.real))].imag)) if len(upper) else None


def two_parameter_document(spec, parameter: str, start: float, stop: float, second: str,
                           start2: float, stop2: float, max_step: float | None = None
                           ) -> dict:
    """The one-parameter document at p2 = start2, with the fold and Hopf curves in
    (p, p2) over [start2, stop2]."""
    model = ContinuationModel(spec, parameter, second)
    model.p2 = (float(start2),)
    run = Continuation(model.at_value(start2, second), parameter, start, stop, max_step)
    doc = run.run()
    doc["parameter2"] = second
    doc["curves"] = []
    step = max_step or abs(stop2 - start2) / 200
    for s in run.specials:
        if s.kind not in CONTINUED:
            continue
        defining = _Defining(model, s.kind)
        y0 = np.concatenate([s.y, [float(start2)]])
        tracer = Tracer(defining, min(start2, stop2), max(start2, stop2), step, step * 1e-7,
                        20000)
        tracer.w = np.concatenate([np.ones(model.n), np.zeros(model.N - model.n), [1.0, 1.0]])
        e = np.zeros(len(y0))
        e[-1] = 1.0 if stop2 > start2 else -1.0
        y0 = tracer.solve_at(y0, y0[-1])
        tau0 = tracer.tangent(y0, e) if y0 is not None else None
        if tau0 is None:
            doc["notes"].append(f"the {s.kind} at {parameter} = {s.y[-1]:.10g} could not "
                                f"be continued in {second}")
            continue
        curve = tracer.trace(y0, tau0, s.kind)
        doc["curves"].append({"kind": s.kind, "points": [
            {"p": float(y[-2]), "p2": float(y[-1]),
             "q": {k: float(v) for k, v in zip(model.names, y, strict=False)},
             "frequency": defining.frequency(y)} for y in curve.ys]})
        if curve.end and curve.end != "range limit":
            doc["notes"].append(f"the {s.kind} curve ends: {curve.end}")
    model.p2 = (float(start2),)
    return doc

