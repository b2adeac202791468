# Figures 5-7 of Udwadia & Bulatovic: Example 8B (Eqs. 130-147), the system (130) on the
# paraboloid x1 = (x2**2 + x3**2)/2 (Eq. 131), k2 = k3 = k = -4, k1 = 2, so rho = 2: the
# origin is unstable and the ring x2**2 + x3**2 = rho**2 of equilibria is stable.
# Same system as specs/paper/ex08b; the initial data are written in the plane
# theta = theta0 through the x1 axis (Eq. 144) so that each orbit of Fig. 5 is one run:
#   q2 = s0 cos(theta0), q3 = s0 sin(theta0)        (s0 = rho + x(0), signed: s0 < 0 is
#   q2_dot = v0 cos(theta0) + eps2,                   the half-plane theta0 + pi)
#   q3_dot = v0 sin(theta0) + eps3                  (v0 = x_dot(0); eps2 = eps3 = 0 keeps
#                                                    theta_dot = 0, so the orbit stays in
#                                                    the plane, angular momentum 0, Eq. 138)
# The Makefile sets s0, v0, theta0 per orbit with --set. Near the origin an orbit on its
# unstable manifold starts at s0 = eps, v0 = sqrt(-k) eps (the homoclinic orbits of
# Fig. 5 and the magenta, red and blue ones of Fig. 6). 16 s is the paper's horizon of
# Fig. 6; the Fig. 5 runs use longer horizons (--t-end) to close the loops.
cdyn: 1
name: fig05_ex08b_plane
description: "Example 8B, k = -4, k1 = 2 (stable ring rho = 2), orbits started in a plane theta = theta0 (Figs. 5-7)"
coordinates: [x1, x2, x3]
parameters:
  k1: 2
  k: -4            # k2 = k3 = k
  rho: sqrt(-2*k/k1)
  theta0: pi/6     # the plane of the orbit
  s0: 2.2          # signed distance from the x1 axis at t = 0 (rho + x(0))
  v0: 0            # x_dot(0)
  eps2: 0
  eps3: 0
potential: "(k1*x1**2 + k*x2**2 + k*x3**2)/2"    # Eq. (130): Q = -[k1*x1, k*x2, k*x3]
constraints:
  holonomic:
    - "x1 - (x2**2 + x3**2)/2"           # Eq. (131)
invariants:
  L_ang: x2*x3_dot - x3*x2_dot           # Eq. (138)
initial:
  q: {x2: s0*cos(theta0), x3: s0*sin(theta0)}
  q_dot: {x2: v0*cos(theta0) + eps2, x3: v0*sin(theta0) + eps3}
simulate:
  t_end: 16
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  every: 0.01
equilibria:
  bounds: {x1: [-1, 5], x2: [-3, 3], x3: [-3, 3]}
