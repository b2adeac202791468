cdyn: 1
name: string_pendulum
description: >-
  a mass on a string of length L (the gap L^2 - x^2 - y^2 >= 0) launched at the bottom
  with v0^2 = 3 g L: the string goes slack at cos(theta) = -1/3 (theta from the bottom),
  the mass flies a parabola and the string catches it again (an impact with e = 0)
parameters: {g: 9.81, L: 1}
coordinates: [x, y]
potential: g*y
constraints:
  unilateral:
    - {gap: "L**2 - x**2 - y**2", restitution: 0, name: string}
initial: {q: {x: 0, y: -L}, q_dot: {x: "sqrt(3*g*L)", y: 0}}
simulate: {t_end: 3, rtol: 1e-11, atol: 1e-12}
output: {samples: 301}
draw: {points: {O: [0, 0], P: [x, y]}, trace: [P]}   # O: the string's end
