# Figures 8 and 9 of Udwadia & Bulatovic: Example 8B (Eqs. 130-147) with k2 = k3 = k = 4,
# k1 = -2, so rho = 2: the origin is stable and the ring x2**2 + x3**2 = rho**2 of
# equilibria is unstable; the heteroclinic orbits lie on h* = -k**2/(2 k1) = 4 (Eq. 147).
# Same parametrization of the initial data as fig05_ex08b_plane_stable_ring.yaml: the
# orbit starts in the plane theta = theta0 (Eq. 144),
#   q2 = s0 cos(theta0), q3 = s0 sin(theta0),
#   q2_dot = v0 cos(theta0) + eps2, q3_dot = v0 sin(theta0) + eps3,
# with s0 = rho + x(0) signed and v0 = x_dot(0). A heteroclinic orbit starts next to a
# ring point on its unstable manifold: s0 = rho - eps, v0 = -lambda eps with
# lambda = sqrt(-k1) rho/sqrt(1 + rho**2) (the eigenvalue after Eq. 143).
cdyn: 1
name: fig08_ex08b_plane
description: "Example 8B, k = 4, k1 = -2 (unstable ring rho = 2), orbits started in a plane theta = theta0 (Figs. 8-9)"
coordinates: [x1, x2, x3]
parameters:
  k1: -2
  k: 4             # k2 = k3 = k
  rho: sqrt(-2*k/k1)
  theta0: pi/6     # the plane of the orbit
  s0: 1            # signed distance from the x1 axis at t = 0 (rho + x(0))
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
