# A bead of mass m on the wire y = x**3 - p*x in a vertical plane, under gravity, with an
# optional viscous damping -c*x_dot of the x motion.
# Equilibria (derived by hand): V = m*g*y restricted to the wire is m*g*(x**3 - p*x),
#   stationary where 3*x**2 = p: none for p < 0, x = 0 at p = 0, x = +-sqrt(p/3) for
#   p > 0 (a fold at p = 0: the two equilibria meet and disappear as p decreases).
#   d2/dx2 = 6*m*g*x: the right one (x = +sqrt(p/3)) is a minimum (stable), the left one
#   a maximum (unstable); at p = 0 the restricted potential m*g*x**3 has an inflection.
#   cdyn continue specs/stability/bead_cubic_wire.yaml --param p=-1:1
cdyn: 1
name: bead_cubic_wire
description: "Bead on the wire y = x**3 - p*x under gravity: a fold of equilibria at p = 0"
coordinates: [x, y]
parameters:
  m: 1
  g: 9.81
  p: 1           # wire shape; equilibria x = +-sqrt(p/3) for p > 0
  c: 0           # damping of the x motion (0: conservative)
  x0: 0.6        # x(0), near the right (stable) equilibrium
mass: [m, m]
potential: "m*g*y"
forces: ["-c*x_dot", "0"]
constraints:
  holonomic:
    - "y - x**3 + p*x"
initial:
  q: {x: x0}
  q_dot: {x: 0}
simulate:
  t_end: 10
  method: DOP853
  rtol: 1e-10
  atol: 1e-12
equilibria:
  bounds: {x: [-2, 2], y: [-10, 10]}
