"""Derived explicit equations equal the paper's (corrected) printed ones.

The references in ``tests/reference/paper_equations.py`` were transcribed from the paper
and checked by an independent sympy derivation of Eq. (5) that shares no code with cdyn;
the errata found are in ``specs/paper/ERRATA.md``. Here cdyn's derivation, from the shipped
specs, must agree with them: ``simplify(cdyn - reference) == 0`` for every coordinate.
"""

from __future__ import annotations

import pytest
import sympy as sp

from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import PAPER_SPECS
from tests.reference import paper_equations as ref

#: reference key -> (spec file, how to specialise the reference, parameters set to values)
CASES = {
    "ex01": ("ex01_nonautonomous_parabola.yaml", None, ()),
    "ex02": ("ex02_hyperbola.yaml", None, ()),
    "ex03_odd": ("ex03_power_constraint_odd.yaml", None, ()),
    "ex03_even": ("ex03_power_constraint_even.yaml", None, ()),
    "ex04a": ("ex04a_free_particle_nonholonomic.yaml", None, ()),
    "ex04b": ("ex04b_invariant_plane.yaml", None, ()),
    "ex05": ("ex05_potential_nonholonomic.yaml", "sin", ()),
    "ex05_sin": ("ex05_potential_nonholonomic.yaml", None, ("delta_x", "delta_y", "delta_z")),
    "ex06a": ("ex06a_circulatory_line_of_equilibria.yaml", None, ()),
    "ex06b": ("ex06b_holonomic_plus_nonholonomic.yaml", None, ()),
    "ex06c": ("ex06c_integrable_pfaffian_pair.yaml", None, ()),
    "ex06d": ("ex06d_nonlinear_pair_holonomic.yaml", None, ()),
    "ex07": ("ex07_linear_nonconservative.yaml", None, ()),
    "ex08a": ("ex08a_parabola_autonomous.yaml", None, ()),
    "ex08b": ("ex08b_paraboloid_ring.yaml", None, ()),
    "ex09a": ("ex09a_isolated_equilibrium.yaml", None, ()),
    "ex09b": ("ex09b_damped_linear.yaml", None, ()),
    "ex09c": ("ex09c_damped_nonlinear.yaml", "sin", ()),
    "ex10a": ("ex10a_line_of_equilibria.yaml", None, ()),
    "ex10b": ("ex10b_no_equilibria.yaml", None, ()),
    "ex11": ("ex11_nonholonomic.yaml", None, ()),
    "ex11_holonomic": ("ex11_with_holonomic.yaml", None, ()),
    "ex12": ("ex12_nine_lines.yaml", None, ()),
}


def _difference_is_zero(expr: sp.Expr) -> bool:
    expr = sp.cancel(sp.together(expr))
    if expr == 0:
        return True
    return sp.simplify(expr) == 0


def test_every_reference_has_a_case():
    assert set(CASES) == set(ref.PAPER_EQUATIONS)


@pytest.mark.parametrize("key", sorted(CASES))
def test_derived_equations_equal_paper(key):
    filename, specialise, zeroed = CASES[key]
    spec = load_spec(PAPER_SPECS / filename)
    system = ConstrainedSystem(spec)
    entry = ref.PAPER_EQUATIONS[key]
    assert [str(c) for c in entry["coordinates"]] == list(spec.coordinates)
    zero = {spec.parameters[name]: 0 for name in zeroed}
    subs = {**entry["substitutions"], **zero}
    # Parameters the engine fixed before differentiation (exponents) take the spec's values.
    subs.update({spec.parameters[k]: spec.parameter_values[k] for k in system.structural})
    for i, (ours, theirs) in enumerate(zip(system.acceleration, entry["q_ddot"], strict=True)):
        if specialise == "sin":
            theirs = ref.substitute_f(theirs, sp.sin(ref.z))
        theirs = sp.sympify(theirs)
        # A spec may name a constant the paper writes as a number (Ex 9B: alpha = 1).
        extra = {sym: spec.parameter_values[name] for name, sym in spec.parameters.items()
                 if sym in ours.free_symbols and sym not in theirs.free_symbols}
        diff = (ours - theirs).subs({**subs, **extra})
        assert _difference_is_zero(diff), f"{key} ({entry['equation']}) row {i}: {diff}"


def test_ex10b_printed_eq171_belongs_to_another_reading():
    """Erratum (ERRATA.md): printed Eq. (171) is Eq. (5) for y'' = x - y' with
    psi = y' - z x' - z'^2/2, not for the system the text states."""
    text = """
coordinates: [x, y, z]
forces: ["y - x_dot", "x - y_dot", "-1 - z_dot"]
constraints: {nonholonomic: ["y_dot - z*x_dot - z_dot**2/2"]}
"""
    system = ConstrainedSystem(load_spec_text(text))
    printed = ref.PRINTED["ex10b"]
    for ours, theirs in zip(system.acceleration, printed, strict=True):
        assert _difference_is_zero(ours - theirs)


def test_redundant_constraints_give_the_same_acceleration():
    single = """
coordinates: [x1, x2]
parameters: {k1: 1, k2: -1, g: 1}
forces: [-k1*x1, -k2*x2]
constraints: {holonomic: ["x1 - x2**2/2 - g*sin(t)"]}
"""
    double = single.replace('["x1 - x2**2/2 - g*sin(t)"]',
                            '["x1 - x2**2/2 - g*sin(t)", "x1 - x2**2/2 - g*sin(t)"]')
    a = ConstrainedSystem(load_spec_text(single))
    b = ConstrainedSystem(load_spec_text(double))
    assert b.has_redundant_constraints and not a.has_redundant_constraints
    for u, v in zip(a.acceleration, b.acceleration, strict=True):
        assert _difference_is_zero(u - v)


def test_example6d_dependent_pair_equals_its_holonomic_reduction():
    """Example 6D: psi1 = x' - y'z' - x'z', psi2 = y' + y'z' + x'z' (nonlinear in the
    velocities) amount to x' = y' = 0. Adding their sum (x' + y' = 0) as a third,
    dependent constraint must not change the acceleration."""
    base = """
coordinates: [x, y, z]
parameters: {alpha: 1}
forces: ["-alpha*y", "alpha*x", "-1"]
constraints:
  nonholonomic: ["x_dot - y_dot*z_dot - x_dot*z_dot", "y_dot + y_dot*z_dot + x_dot*z_dot"]
"""
    extra = base.replace('"y_dot + y_dot*z_dot + x_dot*z_dot"]',
                         '"y_dot + y_dot*z_dot + x_dot*z_dot", "x_dot + y_dot"]')
    a = ConstrainedSystem(load_spec_text(base))
    b = ConstrainedSystem(load_spec_text(extra))
    assert b.has_redundant_constraints
    for u, v in zip(a.acceleration, b.acceleration, strict=True):
        assert _difference_is_zero(u - v)
    # On the constraint set x' = y' = 0 the motion is x'' = y'' = 0, z'' = -1 (ERRATA.md).
    on_set = {sp.Symbol("x_dot", real=True): 0, sp.Symbol("y_dot", real=True): 0}
    values = [sp.simplify(e.subs(on_set)) for e in a.acceleration]
    assert values == [0, 0, -1]
