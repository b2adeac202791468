# Work-precision on Example 4A (Udwadia & Bulatovic, Eqs. 55-58): a free particle under the
# nonholonomic constraint x_dot*z = y_dot. Eq. (58) gives the motion in closed form, so the
# error of every run is measured against the exact solution (the `reference` section).
# Derivation of the reference (checked by hand): x_dot*sqrt(1 + z^2) is constant, z = r t + c.
cdyn: 1
name: ex04a_workprecision
description: "Example 4A work-precision against the closed form Eq. (58)"
coordinates: [x, y, z]
parameters: {a: 0.3, b: -0.2, c: 0.4, p: 1.1, r: 0.7}
constraints:
  nonholonomic: ["x_dot*z - y_dot"]
initial:
  q: {x: a, y: b, z: c}
  q_dot: {x: p, z: r}
simulate: {t_end: 10}
reference:
  q:
    x: p*sqrt(1 + c**2)/r*(asinh(r*t + c) - asinh(c)) + a
    y: p*sqrt(1 + c**2)/r*(sqrt(1 + (r*t + c)**2) - sqrt(1 + c**2)) + b
    z: r*t + c
  source: Eq. (58) of the paper
workprecision:
  methods: [DOP853, RK45, Radau]
  formulations: [standard, constraint-velocity]
  tolerances: "1e-4:1e-12:9"
  repeat: 3
