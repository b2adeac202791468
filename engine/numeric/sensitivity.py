"""Forward sensitivities of Eq. (5): the derivatives of q_ddot with respect to the state
and the parameters, and of the completed initial state, from symbolic derivatives.

The acceleration q_ddot(t, q, q_dot; p) with its multipliers lam solves the KKT system
of Gauss's principle (the Udwadia-Kalaba acceleration is its q_ddot)::

    M q_ddot - A^T lam = Q,        A q_ddot = b.

Differentiating both rows along a direction dz of z = (q, q_dot, p), with the rank of A
constant, gives one linear system for (d q_ddot, d lam)::

    [M  -A^T] [d q_ddot]   [dQ - (dM) q_ddot + (dA)^T lam]
    [A    0 ] [d lam   ] = [db - (dA) q_ddot              ]

whose right-hand sides are directional derivatives derived here symbolically: the
Jacobians, with respect to q, q_dot and the chosen parameters, of M(q) w, A(q, q_dot) w
and A^T mu (w, mu symbol vectors, set to q_ddot and lam at the state), of Q and of b.
Where A is redundant the system is solved by least squares (q_ddot is unique, lam is
not; the minimum-norm lam is used). Baumgarte's b - 2 alpha phi_dot - beta^2 phi (and
b - alpha psi) is differentiated the same way, with alpha and beta as given.

The initial sensitivities are the derivative of the completion of the initial data
(:mod:`cdyn.engine.numeric.initial`): the given values not moved are held, the others
follow phi(q0, p) = 0 and [phi_dot; psi](q0, q_dot0, p) = 0 by the implicit function
theorem (the minimum-norm change of the solved values where more are free than the
constraints fix).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from cdyn.engine.errors import Problem, SpecError
from cdyn.engine.model.system import jacobian
from cdyn.engine.numeric.lambdified import compile_numpy
from cdyn.engine.numeric.parameter_chain import ParameterChain

#: Functions whose derivatives are distributions: the sensitivities are one-sided where
#: their argument changes sign.
NONSMOOTH = (sp.sign, sp.Heaviside, sp.Abs, sp.Piecewise, sp.Min, sp.Max, sp.floor,
             sp.ceiling)


#: Relative cut-off of the KKT matrix's singular values where A has dependent rows: the
#: drift off the constraints makes their dependence inexact by about the tolerance, which
#: must not count as rank.
REDUNDANT_RCOND = 1e-8


@dataclass(frozen=True)
class Target:
    """One quantity whose sensitivities are integrated.

    Attributes
    ----------
    name : str
        As the user wrote it (``c``, ``q0.x``, ``q_dot0.x``).
    kind : {"parameter", "q0", "q_dot0"}
    index : int
        The parameter's index in the model's parameter vector, or the coordinate's.
    """

    name: str
    kind: str
    index: int


def resolve_targets(names: tuple[str, ...], spec, model, field: str) -> list[Target]:
    """The targets named by ``names`` (``simulate.sensitivities`` or ``--sensitivities``).

    Raises
    ------
    SpecError
        A name that is no parameter and no given initial value, or a parameter fixed in
        the derivation (a structural one), naming ``field`` and its YAML line.
    """
    coords = list(spec.coordinates)
    params = list(model.parameter_names)
    structural = set(getattr(model.system, "structural", ()))
    line = spec.lines.get(field, spec.lines.get("simulate"))
    out, problems = [], []
    for name in names:
        group, dot, coord = name.partition(".")
        if dot and group in ("q0", "q_dot0"):
            given = spec.initial.q if group == "q0" else spec.initial.q_dot
            key = coord if group == "q0" else coord + "_dot"
            if coord not in coords:
                problems.append(f"'{name}': {coord!r} is no coordinate (coordinates: "
                                f"{', '.join(coords)})")
            elif key not in given:
                problems.append(f"'{name}': initial.{key} is not given, so it is no input "
                                "(it is solved from the constraints)")
            else:
                out.append(Target(name, group, coords.index(coord)))
        elif name in structural:
            problems.append(f"'{name}' is fixed in the derivation (an exponent or a family "
                            "size), so no derivative with respect to it is derived")
        elif name in params:
            out.append(Target(name, "parameter", params.index(name)))
        else:
            problems.append(f"'{name}' is no parameter and no initial value (parameters: "
                            f"{', '.join(params) or 'none'}; initial values: q0.X, "
                            "q_dot0.X)")
    if problems:
        raise SpecError(spec.source, [Problem(field, p, line) for p in problems])
    return out


def _refuse_unread_initial(spec, chain, targets) -> None:
    """A parameter target used by an initial entry whose derivative is not followed (an
    indexed ``"x[i]"`` entry, a body's initial orientation or rates): refused, since its
    S(0) would silently miss that entry's dependence."""
    problems = []
    for target in targets:
        if target.kind != "parameter":
            continue
        for field, line in chain.unread_uses(target.name):
            problems.append(Problem(
                "simulate.sensitivities", f"'{target.name}' enters the initial entry "
                f"{field} (line {line}), whose derivative the sensitivities do not follow "
                "(written per index or in a body's initial state); give that initial value "
                "as a number or per coordinate", line))
    if problems:
        raise SpecError(spec.source, problems)


class SensitivityTerms:
    """The symbolic derivatives of Eq. (5)'s terms, lambdified, for a set of targets.

    Parameters
    ----------
    model : LambdifiedModel
    targets : list of Target
    baumgarte : (float, float), optional
        alpha, beta when the run's formulation is ``baumgarte`` (b is then corrected).
    """

    def __init__(self, model, targets: list[Target], baumgarte: tuple[float, float] | None
                 = None):
        s = model.system
        self.model, self.targets = model, targets
        self.n, self.m, self.h = s.n, s.m, s.h
        n, m, h = s.n, s.m, s.h
        self.k = len(targets)
        # derivatives by every parameter, combined by P = dp/d(targets) at each run's p
        # (a parameter written as an expression of a target follows it)
        self.chain = ParameterChain(s.spec, model.parameter_names)
        _refuse_unread_initial(s.spec, self.chain, targets)
        self.P = np.zeros((len(model.parameter_names), self.k))
        p_s = tuple(model._p_symbols)
        q, v = tuple(s.q), tuple(s.q_dot)
        w = sp.symbols(f"w0:{n}", cls=sp.Dummy)
        mu = sp.symbols(f"mu0:{max(m, 1)}", cls=sp.Dummy)[:m]
        A, b = s.constraint_equation
        if baumgarte is not None and m:
            alpha, beta = (sp.Float(x) for x in baumgarte)
            g = sp.Matrix.vstack(s.phi_dot, s.psi)
            corr = -alpha * g
            if h:
                corr[:h, 0] = -2 * alpha * g[:h, 0] - beta**2 * s.phi
            b = b + corr
        Mw = s.M * sp.Matrix(w)
        exprs = [jacobian(Mw, q), jacobian(Mw, v), jacobian(Mw, p_s),
                 jacobian(s.Q, q), jacobian(s.Q, v), jacobian(s.Q, p_s)]
        if m:
            Aw, ATmu = A * sp.Matrix(w), A.T * sp.Matrix(mu)
            exprs += [jacobian(ATmu, q), jacobian(ATmu, v), jacobian(ATmu, p_s),
                      jacobian(Aw, q), jacobian(Aw, v), jacobian(Aw, p_s),
                      jacobian(b, q), jacobian(b, v), jacobian(b, p_s)]
        # d sign(u)/du = 2 DiracDelta(u): zero on either side of the kink, where the
        # derivative exists (the warning of :attr:`nonsmooth` says they are one-sided)
        exprs = [_without_deltas(e) for e in exprs]
        self._shapes = [e.shape for e in exprs]
        args = (s.t, list(q), list(v), list(model._p_symbols), list(w), list(mu))
        # lambdified on first use: the compiled backend integrates the rate in C (its own
        # generated copy of these terms) and needs them only for a Python replay
        self._term_exprs, self._term_args, self._compiled_terms = exprs, args, None
        gv = sp.Matrix.vstack(s.phi_dot, s.psi) if m else sp.zeros(0, 1)
        cons = [s.phi_q, jacobian(s.phi, p_s), jacobian(gv, q), jacobian(gv, v),
                jacobian(gv, p_s)]
        cons = [_without_deltas(e) for e in cons]
        self._cons_shapes = [e.shape for e in cons]
        self._constraints = compile_numpy(args[:4], cons)
        self.nonsmooth = sorted({type(a).__name__ for e in (s.M, s.Q, A, b, s.phi, s.psi)
                                 for a in sp.Matrix(e).atoms(*NONSMOOTH)})

    @property
    def _terms(self):
        """The lambdified KKT-derivative terms (made on first use)."""
        if self._compiled_terms is None:
            self._compiled_terms = compile_numpy(self._term_args, self._term_exprs)
        return self._compiled_terms

    def at(self, p: np.ndarray) -> SensitivityTerms:
        """Set P = dp/d(targets) for a run at the parameter vector ``p`` (initial values:
        a zero column, they do not enter F); returns self."""
        self.P = self.chain.matrix([t.name if t.kind == "parameter" else None
                                    for t in self.targets], p)
        return self

    def _params(self, columns: np.ndarray, rows: int) -> np.ndarray:
        """The (rows, k) derivatives by the targets from those by every parameter."""
        return np.asarray(columns, dtype=float).reshape(rows, self.P.shape[0]) @ self.P

    def constraint_derivatives(self, t: float, q: np.ndarray, q_dot: np.ndarray,
                               p: np.ndarray) -> tuple[np.ndarray, ...]:
        """(phi_q (h, n), phi_p (h, k), g_q (m, n), g_q_dot (m, n), g_p (m, k)) with
        g = [phi_dot; psi]: the linearised constraints the sensitivities satisfy."""
        vals = self._constraints(t, q, q_dot, p)
        mats = [np.asarray(v, dtype=float).reshape(shape)
                for v, shape in zip(vals, self._cons_shapes, strict=True)]
        phi_q, phi_p, g_q, g_v, g_p = mats
        return (phi_q, self._params(phi_p, self.h), g_q, g_v, self._params(g_p, self.m))

    def acceleration_derivatives(self, t: float, q: np.ndarray, q_dot: np.ndarray,
                                 p: np.ndarray, M: np.ndarray, Q: np.ndarray,
                                 A: np.ndarray, q_ddot: np.ndarray, redundant: bool = False
                                 ) -> tuple[np.ndarray, np.ndarray]:
        """(d q_ddot/d y (n, 2n), d q_ddot/d p (n, k)) at a state, y = [q, q_dot], from the
        differentiated KKT system (see the module docstring).

        Parameters
        ----------
        M : ndarray (n, n), Q : ndarray (n,), A : ndarray (m, n)
            The terms at the state (b as the run's formulation corrects it is not needed:
            its derivatives are generated).
        q_ddot : ndarray (n,)
            The acceleration the run integrates at the state.
        redundant : bool
            A has dependent rows (the run's rank calibration says so): the KKT matrix is
            singular and the system is solved by least squares.
        """
        n, m = self.n, self.m
        lam = np.linalg.lstsq(A.T, M @ q_ddot - Q, rcond=None)[0] if m else np.zeros(0)
        vals = self._terms(t, q, q_dot, p, q_ddot, lam)
        mats = [np.asarray(v, dtype=float).reshape(shape)
                for v, shape in zip(vals, self._shapes, strict=True)]
        Mw_q, Mw_v, Mw_p, Q_q, Q_v, Q_p = mats[:6]
        r1 = np.hstack([Q_q - Mw_q, Q_v - Mw_v, self._params(Q_p - Mw_p, n)])
        if not m:
            return _split(np.linalg.solve(M, r1), n)
        AT_q, AT_v, AT_p, Aw_q, Aw_v, Aw_p, b_q, b_v, b_p = mats[6:]
        r1 += np.hstack([AT_q, AT_v, self._params(AT_p, n)])
        r2 = np.hstack([b_q - Aw_q, b_v - Aw_v, self._params(b_p - Aw_p, m)])
        K = np.block([[M, -A.T], [A, np.zeros((m, m))]])
        rhs = np.vstack([r1, r2])
        sol = None
        if not redundant:
            try:
                sol = np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                sol = None
        if sol is None or not np.all(np.isfinite(sol)):  # K singular: dependent rows
            sol = np.linalg.lstsq(K, rhs, rcond=REDUNDANT_RCOND)[0]
        return _split(sol[:n], n)

    def initial(self, state, p: np.ndarray) -> np.ndarray:
        """S(0) (2n, k): the derivative of the completed initial state ``state``
        (:class:`~cdyn.engine.numeric.initial.InitialState`) with respect to the targets
        (see the module docstring)."""
        n, k = self.n, self.k
        t0, q0, v0 = state.t0, state.q0, state.q_dot0
        S = np.zeros((2 * n, k))
        held_q = _held(state.q_given, q0)
        held_v = _held(state.q_dot_given, v0)
        # given values written as expressions of a target move with it
        G = self.chain.initial_matrix(self.P, p)
        S[:n][held_q] += G[:n][held_q]
        S[n:][held_v] += G[n:][held_v]
        for j, target in enumerate(self.targets):
            if target.kind == "q0":
                S[target.index, j] = 1.0
            elif target.kind == "q_dot0":
                S[n + target.index, j] = 1.0
        phi_q, phi_p, g_q, g_v, g_p = self.constraint_derivatives(t0, q0, v0, p)
        if self.h:
            free = ~held_q
            rhs = -(phi_q[:, held_q] @ S[:n][held_q] + phi_p)
            S[:n][free] = np.linalg.lstsq(phi_q[:, free], rhs, rcond=None)[0]
        if self.m:
            free = ~held_v
            rhs = -(g_q @ S[:n] + g_v[:, held_v] @ S[n:][held_v] + g_p)
            S[n:][free] = np.linalg.lstsq(g_v[:, free], rhs, rcond=None)[0]
        return S


def _without_deltas(e: sp.Matrix) -> sp.Matrix:
    """``e`` with every DiracDelta (the derivative of a jump) set to 0."""
    return e.applyfunc(lambda x: x.replace(lambda a: isinstance(a, sp.DiracDelta),
                                           lambda a: sp.S.Zero))


def _held(given: np.ndarray, used: np.ndarray) -> np.ndarray:
    """Which initial values the completion held (given, and not moved by a projection)."""
    return ~np.isnan(given) & (given == used)


def _split(D: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(D[:, :2n], D[:, 2n:]): the state's columns and the targets'."""
    return D[:, :2 * n], D[:, 2 * n:]
