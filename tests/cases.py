"""Spec texts run by several test folders (tests/run/, tests/compiled/).

Written here from the paper (not read from specs/), so that an edit of a shipped spec cannot
change what the tests run. Their independent references are in tests/reference/.
"""

#: Example 4A of Udwadia & Bulatovic: psi = x_dot z - y_dot, M = I, Q = 0; closed form Eq. (58).
EX04A = """
cdyn: 1
name: ex04a_test
coordinates: [x, y, z]
parameters: {a: 0.3, b: -0.2, c: 0.4, p: 1.1, r: 0.7}
constraints:
  nonholonomic: ["x_dot*z - y_dot"]
invariants:
  E: (x_dot**2 + y_dot**2 + z_dot**2)/2
initial:
  q: {x: a, y: b, z: c}
  q_dot: {x: p, z: r}
simulate: {t_end: 12, rtol: 1e-12, atol: 1e-13}
output: {samples: 241}
"""

#: Example 1: phi = x1 - x2**2/2 - g sin(t), Q = (-k1 x1, -k2 x2), M = I; reduced
#: equation (24) in tests/reference/solutions.py (ref_ex01).
EX01 = """
cdyn: 1
name: ex01_test
coordinates: [x1, x2]
parameters: {k1: 1, k2: -1, g: 1}
forces: [-k1*x1, -k2*x2]
constraints:
  holonomic: [x1 - x2**2/2 - g*sin(t)]
initial: {q: {x2: 0.5}, q_dot: {x2: 0.5}}
simulate: {t_end: 40, rtol: 1e-12, atol: 1e-14}
output: {samples: 401}
"""

#: A unit Cartesian pendulum, released horizontally: energy (1/2)|v|^2 + g y = 0 and the
#: length 1 are conserved.
PENDULUM = """
cdyn: 1
name: pendulum
coordinates: [x, y]
parameters: {g: 9.81}
potential: g*y
constraints: {holonomic: ["x**2 + y**2 - 1"]}
initial: {q: {x: 1, y: 0}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 6, rtol: 1e-11, atol: 1e-12}
"""

#: A planar double pendulum in Cartesian coordinates (unit masses and rods, two holonomic
#: constraints), hanging straight down: its modes there are omega^2 = g (2 -+ sqrt2), with
#: x1 / x2 = 1 / (1 + sqrt2) in the slow one (tests/analysis/test_modes.py derives them).
DOUBLE_PENDULUM_CARTESIAN = """
cdyn: 1
name: double_pendulum
coordinates: [x1, y1, x2, y2]
parameters: {g: 9.81}
potential: g*y1 + g*y2
constraints:
  holonomic: ["x1**2 + y1**2 - 1", "(x2 - x1)**2 + (y2 - y1)**2 - 1"]
initial: {q: {x1: 0, y1: -1, x2: 0, y2: -2}, q_dot: {x1: 0, y1: 0, x2: 0, y2: 0}}
equilibria: {bounds: {x1: [-3, 3], y1: [-3, 3], x2: [-3, 3], y2: [-3, 3]}}
draw:
  points: {O: [0, 0], A: [x1, y1], B: [x2, y2]}
  joints: [[O, A], [A, B]]
"""
