# A bead of mass m on the wire y = x**4 - a*x**2 in a vertical plane, under gravity.
# Equilibria (derived by hand): V = m*g*y restricted to the wire is
#   m*g*(x**4 - a*x**2), critical at x = 0 and, for a > 0, x = +-sqrt(a/2).
#   d2/dx2 = m*g*(12*x**2 - 2*a): 4*m*g*a > 0 at the minima, -2*m*g*a < 0 at x = 0.
#   At a = 0 the restricted potential is m*g*x**4: a degenerate strict minimum.
# Without damping (c = 0) the Main Result is undecided at the minima (purely imaginary
#   roots) and the Lagrange-Dirichlet theorem proves them stable; with c > 0 the
#   linearisation gives asymptotic stability, and so does Kelvin-Tait-Chetaev/LaSalle.
cdyn: 1
name: bead_quartic_wire
description: "Bead on the wire y = x**4 - a*x**2 under gravity, optional viscous damping -c*x_dot"
coordinates: [x, y]
parameters:
  m: 1
  g: 9.81
  a: 1           # wire shape; minima at x = +-sqrt(a/2)
  c: 0           # damping of the x motion (0: conservative)
  x0: 0.8        # x(0), chosen near the right minimum
mass: [m, m]
potential: "m*g*y"
forces: ["-c*x_dot", "0"]
constraints:
  holonomic:
    - "y - x**4 + a*x**2"
initial:
  q: {x: x0}
  q_dot: {x: 0}
simulate:
  t_end: 10
  method: DOP853
  rtol: 1e-10
  atol: 1e-12
equilibria:
  bounds: {x: [-2, 2], y: [-2, 12]}
