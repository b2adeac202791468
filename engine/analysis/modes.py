"""Modes at an equilibrium: eigenvalues, natural frequencies, damping ratios and shapes.

At an equilibrium (q*, 0) the motion linearised on the constraint manifold is
δq̈ = J_q δq + J_v δq̇ with J_q, J_v the Jacobians of q̈ (Eq. 5) at q̇ = 0, whose
characteristic polynomial is the Main Result's Eq. (125). Each root λ ≠ 0 with
(λ² I − λ J_v − J_q) v = 0 is a mode:

- ``eigenvalue`` λ = [re, im] (of a conjugate pair, the one with im > 0);
- ``frequency`` |λ| (rad/s): the undamped natural frequency of an underdamped pair;
- ``damped_frequency`` |Im λ|;
- ``damping_ratio`` ζ = −Re λ / |λ| for a complex pair (None for a real root, which is
  ``kind: real``: a decaying or growing motion, not an oscillation);
- ``shape`` v, the q part of the eigenvector, scaled so that its largest component is ±1
  and its first nonzero component positive (real parts after the largest component is
  made real); ``phase`` (rad) of each component relative to the largest, for complex
  modes. A mode's shape lies on the tangent space of the constraints (φ_q v = 0 and, at
  q̇ = 0, ψ_q̇ v = 0: Eq. (5) keeps φ̈ = 0 and ψ̇ = 0, and λ ≠ 0), which ``tangency``
  measures.

The roots come from the characteristic polynomial with exact coefficients (the Main
Result's 50-digit root finder), the shapes from the null vector of the quadratic pencil at
each root (an SVD in double precision). The zero roots are counted exactly and their
directions labelled: ``continuum`` (tangent to the equilibrium set: a neighbouring
equilibrium), ``constraint`` (leaving φ = 0, which Eq. (5) only keeps to second order:
φ̈ = 0) and ``nonholonomic`` (a displacement the velocity constraints allow only along other
paths). Modes come in ascending frequency.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from cdyn.engine.analysis.equilibria import EquilibriumSet
from cdyn.engine.analysis.roots import ROOT_DIGITS, numeric_roots
from cdyn.engine.analysis.stability import LAM, ZERO_ROOT_TOL, StabilityAnalysis, _is_zero
from cdyn.engine.model.system import jacobian

#: Roots closer than this (relative to 1 + |λ|) are one multiple root.
MULTIPLE_ROOT_TOL = 1e-9
#: A singular value of the pencil below this (relative to its largest) is a null direction.
NULL_TOL = 1e-8
#: Imaginary (or real) parts below this, relative to |λ|, are the root finder's noise: a
#: real double root printed as 3.30151-6.2571e-08i.
CLEAN_TOL = 1e-12
#: Shape components below this (relative to the largest) are printed as 0.
SHAPE_ZERO = 1e-12


@dataclass
class Mode:
    """One mode (a real root or a conjugate pair) at an equilibrium."""

    eigenvalue: complex
    multiplicity: int
    shape: np.ndarray  # (n,) real
    phase: np.ndarray | None  # (n,) rad, complex modes only
    tangency: float  # max |[phi_q; psi_q_dot] v| (0 on the tangent space)
    #: (n,) the imaginary parts beside ``shape`` (complex modes; zeros for real ones):
    #: shape + i shape_imag is the normalised eigenvector's q part
    shape_imag: np.ndarray | None = None

    @property
    def kind(self) -> str:
        return "real" if self.eigenvalue.imag == 0 else "oscillatory"

    @property
    def frequency(self) -> float:
        return abs(self.eigenvalue)

    @property
    def damped_frequency(self) -> float:
        return abs(self.eigenvalue.imag)

    @property
    def damping_ratio(self) -> float | None:
        if self.kind == "real":
            return None
        return -self.eigenvalue.real / abs(self.eigenvalue) + 0.0  # never -0.0

    def entry(self, names: tuple[str, ...]) -> dict:
        """The JSON entry of the mode."""
        out = {"eigenvalue": [self.eigenvalue.real, self.eigenvalue.imag],
               "kind": self.kind, "multiplicity": self.multiplicity,
               "frequency": self.frequency, "damped_frequency": self.damped_frequency,
               "damping_ratio": self.damping_ratio,
               "shape": {name: float(v) for name, v in zip(names, self.shape, strict=True)},
               "tangency": self.tangency}
        if self.phase is not None:
            out["phase"] = {name: float(v) for name, v in zip(names, self.phase, strict=True)}
        if self.shape_imag is not None:
            out["shape_imag"] = {name: float(v) for name, v in
                                 zip(names, self.shape_imag, strict=True)}
        return out


@dataclass
class ModeSet:
    """The modes at one equilibrium point."""

    point: dict[str, float]
    modes: list[Mode]
    zero_roots: int
    zero_directions: list[tuple[str, np.ndarray]] = field(default_factory=list)
    set_index: int | None = None
    set_kind: str = "isolated"

    def entry(self, names: tuple[str, ...]) -> dict:
        eigen = [[0.0, 0.0]] * self.zero_roots
        for m in self.modes:
            for _ in range(m.multiplicity):
                eigen.append([m.eigenvalue.real, m.eigenvalue.imag])
                if m.kind == "oscillatory":
                    eigen.append([m.eigenvalue.real, -m.eigenvalue.imag])
        return {"q": dict(self.point), "set": self.set_index, "set_kind": self.set_kind,
                "eigenvalues": eigen,
                "modes": [m.entry(names) for m in self.modes],
                "zero_roots": {"count": self.zero_roots, "directions": [
                    {"kind": kind, "shape": {n: float(x) for n, x in zip(names, v, strict=True)}}
                    for kind, v in self.zero_directions]}}


def _numeric(matrix: sp.Matrix) -> np.ndarray:
    """A numeric sympy matrix as float64."""
    if not matrix.shape[0]:
        return np.zeros(matrix.shape)
    return np.array(sp.N(matrix, ROOT_DIGITS).tolist(), dtype=complex).real.astype(float)


def _clean(root: complex) -> complex:
    """Drop an imaginary or real part below the root's accuracy."""
    scale = max(abs(root), 1e-300)
    re = 0.0 if abs(root.real) < CLEAN_TOL * scale else root.real
    im = 0.0 if abs(root.imag) < CLEAN_TOL * scale else root.imag
    return complex(re, im)


def _group(roots: list[complex]) -> list[tuple[complex, int]]:
    """Roots with their multiplicities (close ones merged, their mean kept)."""
    groups: list[list[complex]] = []
    for r in sorted(roots, key=lambda z: (abs(z), z.imag)):
        for g in groups:
            if abs(r - g[0]) <= MULTIPLE_ROOT_TOL * (1 + abs(r)):
                g.append(r)
                break
        else:
            groups.append([r])
    return [(complex(np.mean(g)), len(g)) for g in groups]


def _normalise(v: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(shape, phase, imaginary parts): largest component ±1 (made real), first nonzero
    component positive; the phases (rad) relative to the largest and the imaginary parts
    for a complex vector (None for a real one)."""
    k = int(np.argmax(np.abs(v)))
    w = v / v[k]  # largest component 1, real
    complex_mode = np.iscomplexobj(w) and np.max(np.abs(w.imag)) > SHAPE_ZERO
    shape = np.real(w).astype(float)
    shape[np.abs(shape) < SHAPE_ZERO] = 0.0
    first = np.flatnonzero(shape)
    if len(first) and shape[first[0]] < 0:
        w = -w
        shape = -shape + 0.0  # never -0.0
    if not complex_mode:
        return shape, None, None
    imag = np.imag(w).astype(float)
    imag[np.abs(imag) < SHAPE_ZERO] = 0.0
    phase = np.where(np.abs(w) > SHAPE_ZERO, np.angle(w), 0.0)
    return shape, phase, imag + 0.0


class ModeAnalysis:
    """The linearisation of a problem, evaluated at points (see the module docstring)."""

    def __init__(self, analysis: StabilityAnalysis):
        self.analysis = analysis
        system = analysis.problem.system
        subs = system.spec.parameter_substitution()
        zero_v = {v: 0 for v in system.q_dot}
        self.q = tuple(system.q)
        self.names = tuple(str(s) for s in system.q)
        rows = []
        if system.h:
            rows.append(jacobian(system.phi, system.q))
        if system.u:
            rows.append(jacobian(system.psi, system.q_dot))
        self.A0 = (sp.Matrix.vstack(*rows) if rows else sp.zeros(0, system.n)) \
            .xreplace(subs).xreplace(zero_v)
        self.holonomic_rows = system.h

    def at(self, point: dict[str, float], tangent: np.ndarray | None = None) -> ModeSet:
        """The modes at ``point`` (coordinate name -> value); ``tangent`` (n, d) spans the
        equilibrium set's tangent there (a continuum), for the zero roots' labels."""
        a = self.analysis
        values = {q: sp.Float(point[str(q)], ROOT_DIGITS) for q in self.q}
        Jq = a.J_q.xreplace(values)
        Jv = a.J_v.xreplace(values)
        core = (LAM**2 * sp.eye(a.n) - LAM * Jv - Jq).det(method="berkowitz")
        coeffs = [sp.N(c, ROOT_DIGITS) for c in sp.Poly(sp.expand(core), LAM).all_coeffs()]
        while len(coeffs) > 1 and _is_zero(coeffs[0]):
            coeffs.pop(0)
        zeros = 0
        while len(coeffs) > 1 and _is_zero(coeffs[-1]):
            coeffs.pop()
            zeros += 1
        roots = [_clean(r) for r in numeric_roots(coeffs, fast=False)]
        nonzero = [r for r in roots if abs(r) > ZERO_ROOT_TOL * (1 + abs(r))]
        zeros += len(roots) - len(nonzero)
        Jq_f, Jv_f = _numeric(Jq), _numeric(Jv)
        A0 = _numeric(self.A0.xreplace(values))
        modes = []
        for root, mult in _group([r for r in nonzero if r.imag >= 0]):
            pencil = root**2 * np.eye(a.n) - root * Jv_f - Jq_f
            _, s, vh = np.linalg.svd(pencil)
            null = [vh[-1 - j].conj() for j in range(mult)
                    if s[-1 - j] <= NULL_TOL * max(s[0], 1.0)] or [vh[-1].conj()]
            for v in null:
                if root.imag == 0:
                    v = np.real(v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))])))
                shape, phase, imag = _normalise(v)
                tangency = float(np.max(np.abs(A0 @ v)) / np.max(np.abs(v))) \
                    if A0.shape[0] else 0.0
                modes.append(Mode(root, 1 if len(null) > 1 else mult, shape, phase,
                                  tangency, imag))
        modes.sort(key=lambda m: (m.frequency, m.eigenvalue.real))
        return ModeSet(dict(point), modes, zeros, self._zero_directions(Jq_f, A0, tangent))

    def _zero_directions(self, Jq: np.ndarray, A0: np.ndarray, tangent: np.ndarray | None
                         ) -> list[tuple[str, np.ndarray]]:
        """Labelled directions v with J_q v = 0: the eigenvectors (v, 0) of the zero
        roots."""
        n = Jq.shape[0]
        _, s, vh = np.linalg.svd(Jq) if n else (None, np.zeros(0), np.zeros((0, 0)))
        rank = int(np.sum(s > NULL_TOL * max(s[0] if len(s) else 0.0, 1.0)))
        null = vh[rank:].T  # (n, k)
        out: list[tuple[str, np.ndarray]] = []
        if not null.shape[1]:
            return out
        basis = null
        if tangent is not None and tangent.size:
            # the continuum's own directions first, then the rest orthogonal to them
            t, _ = np.linalg.qr(tangent)
            for v in t.T:
                out.append(("continuum", _normalise(v)[0]))
            rest = basis - t @ (t.T @ basis)
            u, sv, _ = np.linalg.svd(rest, full_matrices=False)
            basis = u[:, sv > NULL_TOL * max(sv[0] if len(sv) else 0.0, 1.0)]
        h = self.holonomic_rows
        for v in basis.T:
            if h and np.max(np.abs(A0[:h] @ v)) > NULL_TOL:
                kind = "constraint"
            elif A0.shape[0] > h and np.max(np.abs(A0[h:] @ v)) > NULL_TOL:
                kind = "nonholonomic"
            else:
                kind = "continuum"
            out.append((kind, _normalise(v)[0]))
        return out


def set_tangent(s: EquilibriumSet, values: dict, q: tuple) -> np.ndarray:
    """The tangent (n, d) of a continuum's parametrization at parameter ``values``."""
    if not s.parameters:
        return np.zeros((len(q), 0))
    cols = []
    for p in s.parameters:
        col = [sp.N(sp.diff(s.parametrization.get(qi, qi), p).xreplace(values), 30)
               for qi in q]
        cols.append([float(c) for c in col])
    return np.array(cols, dtype=float).T
