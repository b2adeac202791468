cdyn: 1
name: sphere_slide
description: >-
  a particle sliding off the top of a frictionless circle of radius R with speed v0:
  it leaves the surface at cos(theta) = 2/3 + v0^2/(3 g R), then flies a parabola
parameters: {g: 9.81, R: 1, v0: 0.5}
coordinates: [x, y]
potential: g*y
constraints:
  unilateral:
    - {gap: "x**2 + y**2 - R**2", name: surface}
initial: {q: {x: 0, y: R}, q_dot: {x: v0, y: 0}}
simulate: {t_end: 1.5, rtol: 1e-11, atol: 1e-12}
output: {samples: 151}
draw: {points: {O: [0, 0], P: [x, y]}, trace: [P]}   # O: the circle's centre
