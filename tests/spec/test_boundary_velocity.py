"""The velocity of a boundary value is the time derivative of its value.

Before, ``x_dot[i-1]`` reaching a boundary value was refused ("x[0] is a boundary value:
it has no velocity"), so a moving wall ``"x[0]": "sin(t)"`` (the spec reference's own
example) could enter neither T nor D: a damper to a moving wall could not be written.
Now ``x_dot[0]`` is d/dt of the value (0 for a constant, ``cos(t)`` for ``sin(t)``, the
chain rule through the coordinates it names).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import cdyn
from cdyn.engine.spec.document import load_spec_text
from tests.spec.helpers import errors, only

M, K, C = 1, 4, sp.Rational(1, 2)
WALL = f"""\
parameters: {{N: 1, k: {K}, c: {C}, m: {M}}}
indices: {{i: 1..N}}
coordinates: ["x[i]"]
boundary: {{"x[0]": "sin(t)"}}
kinetic_energy: "sum(m*x_dot[i]**2/2 for i in 1..N)"
potential: "sum(k*(x[i] - x[i-1])**2/2 for i in 1..N)"
dissipation: "sum(c*(x_dot[i] - x_dot[i-1])**2/2 for i in 1..N)"
invariants: {{relative_velocity: "x_dot[1] - x_dot[0]"}}
simulate: {{t_end: 10, rtol: 1e-11, atol: 1e-12, method: DOP853}}
output: {{samples: 201}}
"""


def _exact():
    """x(t) of m x'' = -k (x - sin t) - c (x' - cos t), x(0) = x'(0) = 0, by sympy's
    dsolve: the mass on a spring and damper to a wall moving as sin(t)."""
    t = sp.Symbol("t", real=True)
    x = sp.Function("x")
    ode = sp.Eq(M * x(t).diff(t, 2), -K * (x(t) - sp.sin(t)) - C * (x(t).diff(t) - sp.cos(t)))
    solution = sp.dsolve(ode, x(t), ics={x(0): 0, x(t).diff(t).subs(t, 0): 0}).rhs
    return (sp.lambdify(t, solution, "numpy"),
            sp.lambdify(t, solution.diff(t) - sp.cos(t), "numpy"))


def test_mass_tied_to_a_moving_wall_follows_the_forced_oscillator():
    """Through cdyn.run in memory: the position and the velocity relative to the wall
    (an invariant naming x_dot[0]) match the exact solution of the forced, damped
    oscillator."""
    spec = load_spec_text(WALL, "wall.yaml")
    result = cdyn.run(spec)
    assert result.ok, result.message
    position, relative = _exact()
    t = result.t
    assert t[-1] == pytest.approx(10)
    np.testing.assert_allclose(result.coordinate("x1"), position(t), atol=1e-8)
    np.testing.assert_allclose(result.invariants["relative_velocity"], relative(t), atol=1e-8)


def test_velocity_of_a_constant_boundary_value_is_zero():
    spec = load_spec_text("""\
parameters: {N: 2}
indices: {i: 1..N}
coordinates: ["x[i]"]
boundary: {"x[0]": 3}
dissipation: "sum((x_dot[i] - x_dot[i-1])**2/2 for i in 1..N)"
""")
    x1_dot, x2_dot = spec.q_dot
    assert sp.expand(spec.dissipation - (x1_dot**2 + (x2_dot - x1_dot)**2) / 2) == 0


def test_velocity_of_a_boundary_value_naming_coordinates_uses_the_chain_rule():
    """x[0] = L*cos(y) + t**2 moves with the coordinate y: its velocity is
    -L*sin(y)*y_dot + 2*t."""
    spec = load_spec_text("""\
parameters: {N: 1, L: 2}
indices: {i: 1..N}
coordinates: ["x[i]", y]
boundary: {"x[0]": "L*cos(y) + t**2"}
forces: {y: "x_dot[0]"}
""")
    y, y_dot = spec.q[1], spec.q_dot[1]
    L, t = spec.parameters["L"], spec.t
    assert sp.simplify(spec.forces[1] - (-L * sp.sin(y) * y_dot + 2 * t)) == 0


def test_velocity_of_a_boundary_value_naming_a_velocity_is_refused():
    only(errors("""\
    parameters: {N: 1}
    indices: {i: 1..N}
    coordinates: ["x[i]", y]
    boundary: {"x[0]": "y_dot"}
    forces: {y: "x_dot[0]"}
    """), 5, "forces.y", r"names the velocity 'y_dot': its derivative would need accelerations")


def test_velocity_key_in_boundary_says_it_follows_from_the_value():
    only(errors("""\
    parameters: {N: 1}
    indices: {i: 1..N}
    coordinates: ["x[i]"]
    boundary: {"x[0]": 0, "x_dot[0]": 1}
    forces: {x1: "x_dot[0] + x[0]"}
    """), 4, "boundary.x_dot[0]", r"follows from the value of x\[0\]")
