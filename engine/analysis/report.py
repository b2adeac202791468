"""Text reports of `cdyn check` and `cdyn equations` (the CLI only prints them)."""

from __future__ import annotations

import numpy as np
import sympy as sp

from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.numeric.initial import consistent_initial_state
from cdyn.engine.numeric.lambdified import LambdifiedModel
from cdyn.engine.spec.document import Spec


def _fmt(x: float) -> str:
    return f"{x:.10g}"


def check_report(spec: Spec) -> str:
    """Validate everything `check` promises and return the summary text.

    Raises
    ------
    SpecError
        When the initial data are inconsistent under ``consistency: check`` or cannot be
        made consistent, or the mass matrix is not positive definite there.
    """
    system = ConstrainedSystem(spec)
    model = LambdifiedModel(system)
    state = consistent_initial_state(model)
    lines = [f"{spec.name}: {spec.description}" if spec.description else spec.name,
             f"  source        {spec.source}"]
    lines.append(f"  coordinates   n = {system.n}: {', '.join(spec.coordinates)}")
    lines.append(f"  constraints   h = {system.h} holonomic, u = {system.u} nonholonomic, "
                 f"m = {system.m}")
    if spec.unilateral:  # the gaps g >= 0 (not in m: rows of A only while active)
        lines.append(f"  unilateral    {len(spec.unilateral)} row(s): " + ", ".join(
            f"{r.name} ({r.text} >= 0, restitution "
            f"{float(r.restitution.subs(spec.parameter_substitution())):g})"
            for r in spec.unilateral))
    if system.is_autonomous:
        lines.append("  autonomous    yes")
    else:
        where = [name for name, piece in (("mass", system.M), ("forces", system.Q),
                                          ("holonomic constraints", system.phi),
                                          ("nonholonomic constraints", system.psi))
                 if system.t in piece.free_symbols]
        lines.append(f"  autonomous    no (t appears in the {', '.join(where)})")
    lines.append(f"  mass          {_mass_form(system)}" + (
        " (the default: the spec gives no `mass`, so M = I and every force is an "
        "acceleration)" if spec.mass_defaulted else ""))
    if spec.dissipation is not None:
        lines.append("  dissipation   Rayleigh function D: adds -dD/dq_dot to the forces")
    if spec.energy_verdict is not None:
        lines.append(f"  energy        {_energy_line(spec)}")
    if spec.parameter_values:
        lines.append("  parameters    " + ", ".join(
            f"{k} = {_fmt(float(v))}" for k, v in spec.parameter_values.items()))
    if spec.invariants:
        lines.append(f"  invariants    {', '.join(spec.invariants)}")
    t0 = state.t0
    lines.append(f"  initial state t = {_fmt(t0)}: " + ", ".join(
        f"{c} = {_fmt(v)}" for c, v in zip(spec.coordinates, state.q0, strict=True)))
    lines.append("                " + ", ".join(
        f"{c}_dot = {_fmt(v)}" for c, v in zip(spec.coordinates, state.q_dot0, strict=True)))
    for item in state.solved:
        lines.append(f"    solved      {item}")
    for note in state.notes:
        lines.append(f"    note        {note}")
    if state.residuals:
        worst = max(state.residuals.items(), key=lambda kv: kv[1])
        lines.append(f"  residuals     max {worst[1]:.3e} ({worst[0]}); tolerance "
                     f"{spec.initial.tolerance:g} ({spec.initial.consistency})")
    if system.m:
        M, Q, A, b = model.dynamics(t0, state.q0, state.q_dot0, model.p)
        A = np.asarray(A, dtype=float).reshape(system.m, system.n)
        s = np.linalg.svd(A, compute_uv=False)
        rank = int((s > 1e-10 * max(1.0, s.max(initial=0.0))).sum())
        if rank < system.m:
            lines.append(f"  rank A        {rank} at the initial state (< m = {system.m}: the "
                         "constraints are redundant there; the Moore-Penrose form handles it)")
        else:
            lines.append(f"  rank A        {rank} at the initial state (= m)")
    for warning in [*spec.warnings, *(w.message for w in state.warnings)]:
        lines.append(f"  warning       {warning}")
    lines.append("  status        valid")
    return "\n".join(lines)


def _mass_form(system: ConstrainedSystem) -> str:
    """Which form gave M: the `mass` kind as written, or the kinetic energy's parts."""
    parts = system.kinetic_energy_parts
    if parts is None:
        return system.spec.mass_kind
    present = " + ".join(name for name, part in zip(("T2", "T1", "T0"), parts, strict=True)
                         if part != 0)
    return (f"from kinetic_energy T = {present}: M = d2T/dq_dot dq_dot, velocity forces "
            "dT/dq - (d2T/dq_dot dq) q_dot - d2T/dq_dot dt")


def _energy_line(spec: Spec) -> str:
    """Whether the spec's energy is conserved, and which invariant records it."""
    verdict = spec.energy_verdict
    if verdict.conserved and spec.unilateral and verdict.name not in spec.invariants:
        return (f"conserved between impacts: {verdict.name} = {verdict.reason}; impacts with "
                "restitution < 1 dissipate, so it is no invariant (a run records E and its "
                "balance E - E(0) - W, the losses as jumps of W)")
    if verdict.conserved:
        recorded = "" if verdict.name in spec.invariants else " (name taken; not recorded)"
        return f"conserved: {verdict.name} = {verdict.reason}{recorded}"
    # A run records E and its balance E - E(0) - W (with W, the work, integrated as a
    # state) instead of an energy drift; an invariant the spec names 'energy' is its own.
    balance = "a run records E = q_dot^T M q_dot / 2 + V and its balance E - E(0) - W"
    if "energy" in spec.invariants and "invariants.energy" in spec.lines:
        return f"not conserved ({verdict.reason}); {balance} (the spec's 'energy' is its own)"
    return f"not conserved ({verdict.reason}); no energy invariant ({balance})"


def equations_report(spec: Spec, *, latex: bool = False, multipliers: bool = False,
                     numeric: bool = False) -> str:
    """The explicit equations of motion, the constraint equation and optionally lambda."""
    system = ConstrainedSystem(spec)
    subs = spec.parameter_substitution() if numeric else {}

    dots = {v: rf"\dot{{{sp.latex(c)}}}" for c, v in zip(system.q, system.q_dot, strict=True)}

    def show(expr: sp.Expr) -> str:
        if subs:
            expr = sp.cancel(expr.subs(subs))
        return sp.latex(expr, symbol_names=dots) if latex else sp.sstr(expr)

    accel = system.acceleration
    lines = [f"# {spec.name}: explicit equations of motion (Udwadia-Kalaba, Eq. 5)"]
    if system.has_redundant_constraints:
        lines.append("# the constraints are dependent: A M^-1 A^T is singular; the "
                     "Moore-Penrose inverse is used")
    if spec.kinetic_energy is not None:
        lines.append("# derived from kinetic_energy: M = d2T/dq_dot dq_dot; Q = forces - dV/dq "
                     "+ dT/dq - (d2T/dq_dot dq) q_dot - d2T/dq_dot dt - dD/dq_dot")
        for i in range(system.n):
            row = ", ".join(show(system.M[i, j]) for j in range(system.n))
            lines.append(f"M[{i}] = [{row}]    Q[{i}] = {show(system.Q[i])}")
    for c, expr in zip(spec.coordinates, accel, strict=True):
        lhs = f"\\ddot{{{sp.latex(sp.Symbol(c))}}}" if latex else f"{c}_ddot"
        lines.append(f"{lhs} = {show(expr)}")
    if system.m:
        lines.append("# constraint equation A q_ddot = b (phi differentiated twice, psi once)")
        A, b = system.constraint_equation
        for i in range(system.m):
            row = ", ".join(show(A[i, j]) for j in range(system.n))
            lines.append(f"A[{i}] = [{row}]    b[{i}] = {show(b[i])}")
    if multipliers and system.m:
        lines.append("# Lagrange multipliers (minimum norm; Eq. 10 when rank A = m)")
        for i, lam in enumerate(system.multipliers):
            lines.append(f"lam[{i}] = {show(lam)}")
    return "\n".join(lines)
